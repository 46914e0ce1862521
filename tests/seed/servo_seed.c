/*
 * The seed's servo.c (thesis Appendix A.1) transcribed as printed, kept as a
 * test oracle: the cleaned-up firmware must match it bit for bit.  Only the
 * scan's OCR damage is repaired: `taulmax` -> tau1max, `Fs1=11,` -> `Fs1=11;`,
 * a `)` that closes a block -> `}`.  K&R style, globals and goto are the
 * seed's.  Compiled with -std=gnu89 (implicit int) and the firmware's flags.
 */
#include "cntrl.h"
#include <math.h>

int32_t pos1, pos2, u1, u2;
float ref1, ref2, Host_Trigger, User1, User2;
float User_Data[8];

#define PTS 2503
#define MAX_TAU1 200
#define MAX_TAU2 20

#define VVFF_lamap2 15.0
#define VVFF_lamai2 0.01
#define VVFF_Fv2 25.0
#define VVFF_beta32 0
#define VVFF_beta02 0
#define VVFF_beta12 0
#define VVFF_gamma02 5.0
#define VVFF_gamma12 5.0
#define VVFF_gamma32 5.0
#define VVFF_z02 0.0
#define VVFF_z12 0.0

#define VVFF_lamap1 15.0
#define VVFF_lamai1 0.01
#define VVFF_Fv1 100.0
#define VVFF_beta31 0
#define VVFF_beta01 0
#define VVFF_beta11 0
#define VVFF_gamma01 5.0
#define VVFF_gamma11 5.0
#define VVFF_gamma31 5.0
#define VVFF_z01 0.0
#define VVFF_z11 0.0

#define VVFF_p1 1.7
#define VVFF_p2 0.5
#define VVFF_p3 0.5
#define VVFF_f1 0.0
#define VVFF_f2 0.0
#define VVFF_g1 0.0
#define VVFF_g2 0.0
#define VVFF_gAmmap1 1.0
#define VVFF_gAmmap2 .2
#define VVFF_gAmmap3 .2
#define VVFF_gAmmaf1 1
#define VVFF_gAmmaf2 1
#define VVFF_gAmmag1 1
#define VVFF_gAmmag2 1

float VF_tau2max=19;
float VF_tau1max=121;
float VF_csaveflag=99;

float VF_abs_err1=0;
float VF_abs_err2=0;
float abs_err1=0;
float abs_err2=0;

float tau2max=19;
float tau1max=121;

float c2r=0.00004091,t2c_1=8.3551,t2c_2=51.75;
float pi=3.1415927;
float v2c=204.8;
float Ts=0.002;
float alpha=0.0;
float l1=14.5*0.0254,l2=9.5*0.0254;

float c2=0,s2=0,c12=0,s12=0;

int iSave=0;
int iDisplay=0;

float tau1=0,tau2=0;

float TF_output[0x8000];
float TF_q1[PTS];
float TF_q2[PTS];
float TF_dq1[PTS];
float TF_dq2[PTS];
float TF_ddq1[PTS];
float TF_ddq2[PTS];
float p1=3.4, p2=0.4, p3=0.3;
float ft_data[3];

float kp1=85*24,kp2=18*4;
float kd1=1.9*24,kd2=1.9*4;
float ki1=0, ki2=0;
float VF_kp1=85*24,VF_kp2=18*4;
float VF_kd1=1.9*24,VF_kd2=1.9*4;

float VF_u1=0, VF_u2=0;
float VF_q1=0, VF_q2=0;
float VF_display=0;
float VF_controlflag=10.0; /*PD*/
float VF_controlflag1=0;
float VF_csaveflag1=0;
int controlflag=0;

float VF_lamap2=15, VF_lamai2=0;
float VF_lamap1=20, VF_lamai1=0;
float VF_Fv1=VVFF_Fv1;
float VF_Fv2=VVFF_Fv2;

float VF_beta32=0, VF_beta02=0, VF_beta12=0;
float VF_gamma02=5, VF_gamma12=5, VF_gamma32=5;
float Fc2=0.7805, Fs2=1.6;
float inv_vs2=(1.0/0.096)*(1.0/0.096);
float VF_z02=0, VF_z12=0, varphi2=0;

float VF_beta31=0, VF_beta01=0, VF_beta11=0;
float VF_gamma01=5, VF_gamma11=5, VF_gamma31=5;
float Fc1=1.857, Fs1=11;
float inv_vs1=(1.0/0.14)*(1.0/0.14);
float VF_z01=0, VF_z11=0, varphi1=0;

float oldp1=0, oldp2=0, oldp3=0, oldf1=0;
float oldf2=0, oldg1=0, oldg2=0;
float VF_p1=1.7, VF_p2=0.5, VF_p3=0.5;
float VF_f1=0.0, VF_f2=0.0;
float VF_g1=0.0, VF_g2=0.0;
float VF_gAmmap1=1, VF_gAmmap2=.2, VF_gAmmap3=.2;
float VF_gAmmaf1=0, VF_gAmmaf2=0;
float VF_gAmmag1=0, VF_gAmmag2=0;

int VI_PTS=PTS; /* # of pts in a circle*/
int pts=0;
float VF_CYCNUM=0.0; /*# of circle*/

float serr1=0, serr2=0, rate_fv=1.0;
float err1=0, err2=0, olderr1=0, olderr2=0;
float derr1=0, derr2=0;
float ev1=0, ev2=0;

int i=0, j=0; /* counters or index */
unsigned long k=0; /* index for saving data*/
float r1=0, r2=0;
float qq1=0, qq2=0;

float q1d, q2d, dq1d, dq2d, ddq1d, ddq2d;

float dq1r=0,dq2r=0,ddq1r=0,ddq2r=0,oldq1=0;
float oldq2=0,dq1=0,dq2=0,olddq1=0,olddq2=0,ddq1=0,ddq2=0;

float tmp1=0,tmp2=0,tmp3=0;
float Yp11=0,Yp12=0,Yp13=0,Yp21=0,Yp22=0,Yp23=0;

init_control()
{
    i=0;
    k=0;
    VI_PTS=1300;
    Ts=0.002;
    r1=0;
    r2=0;
    User_Data[0]=0;
    VF_CYCNUM=1;
    serr1=0;
    serr2=0;
}

control()
{
    qq1=(float)pos1;qq2=(float)pos2;

    kp1=VF_kp1;
    kp2=VF_kp2;
    kd1=VF_kd1;
    kd2=VF_kd2;
    controlflag=(int)VF_controlflag;
    pts=VI_PTS;

    tau2max=VF_tau2max;
    tau1max=VF_tau1max;

/* inactive the robot */
if(controlflag==100)
{
    i=0;
    k=0;
    u1=0;
    u2=0;
    ref1=pos1;
    ref2=pos2;
    Host_Trigger=0.0;
    goto m1;
}
else if(controlflag==98)
{
    i=0;
    k=0;
    u1=0;
    u2=0;
    ref1=pos1;
    ref2=pos2;
    Host_Trigger=0.0;
    goto m1;
}
else if(controlflag==97)
{
    i=0;
    k=0;
    u1=0;
    u2=0;
    ref1=0;
    ref2=0;
    Host_Trigger=0.0;
    goto m1;
}
else if(controlflag==99)
{
    VF_lamap2=VVFF_lamap2;
    VF_lamai2=VVFF_lamai2;
    VF_Fv2=VVFF_Fv2;
    VF_beta32=VVFF_beta32;
    VF_beta02=VVFF_beta02;
    VF_beta12=VVFF_beta12;
    VF_gamma02=VVFF_gamma02;
    VF_gamma12=VVFF_gamma12;
    VF_gamma32=VVFF_gamma32;
    VF_z02=VVFF_z02;
    VF_z12=VVFF_z12;

    VF_lamap1=VVFF_lamap1;
    VF_lamai1=VVFF_lamai1;
    VF_Fv1=VVFF_Fv1;
    VF_beta31=VVFF_beta31;
    VF_beta01=VVFF_beta01;
    VF_beta11=VVFF_beta11;
    VF_gamma01=VVFF_gamma01;
    VF_gamma11=VVFF_gamma11;
    VF_gamma31=VVFF_gamma31;
    VF_z01=VVFF_z01;
    VF_z11=VVFF_z11;

    VF_p1=VVFF_p1;
    VF_p2=VVFF_p2;
    VF_p3=VVFF_p3;
    VF_f1=VVFF_f1;
    VF_f2=VVFF_f2;
    VF_g1=VVFF_g1;
    VF_g2=VVFF_g2;
    VF_gAmmap1=VVFF_gAmmap1;
    VF_gAmmap2=VVFF_gAmmap2;
    VF_gAmmap3=VVFF_gAmmap3;
    VF_gAmmaf1=VVFF_gAmmaf1;
    VF_gAmmaf2=VVFF_gAmmaf2;
    VF_gAmmag1=VVFF_gAmmag1;
    VF_gAmmag2=VVFF_gAmmag2;

    VF_controlflag=0;
    goto m1;
}
/* home the robot */
else if(controlflag==7)
{
    olderr1=err1; olderr2=err2;

    err1=c2r*qq1-VF_q1;
    err2=c2r*qq2-VF_q2;

    derr1=(err1-olderr1)/Ts;
    derr2=(err2-olderr2)/Ts;

    serr1+=err1*Ts;serr2+=err2*Ts;

    dq1=c2r*(qq1-oldq1)/Ts;
    dq2=c2r*(qq2-oldq2)/Ts;

    ddq1=c2r*(dq1-olddq1)/Ts;
    ddq2=c2r*(dq2-olddq2)/Ts;

    oldq1=qq1;oldq2=qq2;
    olddq1=dq1;olddq2=dq2;

    tmp1=(kp1*err1+kd1*derr1+ki1*serr1);
    tmp2=(kp2*err2+kd2*derr2+ki2*serr2);

    if(tmp2>tau2max)tmp2=tau2max;
    else if (tmp2<-tau2max)tmp2=-tau2max;

    if(tmp1>tau1max)tmp1=tau1max;
    else if (tmp1<-tau1max)tmp1=-tau1max;

    u1=- (int) (tmp1*t2c_1);
    u2=- (int) (tmp2*t2c_2);
    goto m1;
}

if(Host_Trigger==1.0)
{
  if(i<pts)
  {
    q1d=TF_q1[i];
    q2d=TF_q2[i];
    dq1d=TF_dq1[i];
    dq2d=TF_dq2[i];
    ddq1d=TF_ddq1[i];
    ddq2d=TF_ddq2[i];

    olderr1=err1; olderr2=err2;
    err1=c2r*qq1-q1d;
    err2=c2r*qq2-q2d;

    derr1=(err1-olderr1)/Ts;
    derr2=(err2-olderr2)/Ts;

    serr1+=err1*Ts; serr2+=err2*Ts;

    abs_err1=(err1>0)?abs_err1+err1:abs_err1-err1;
    abs_err2=(err2>0)?abs_err2+err2:abs_err2-err2;

    dq1=c2r*(qq1-oldq1)/Ts;
    dq2=c2r*(qq2-oldq2)/Ts;

    oldq1=qq1;oldq2=qq2;

    rate_fv=1.0;
    c2=cos(qq2*c2r);s2=sin(qq2*c2r);
    tmp2=100.0;

    if (controlflag==10.0)
    {
        /*pd_part();*/
        tau1=-(kp1*err1+kd1*derr1);
        tau2=-(kp2*err2+kd2*derr2);
    }
    else if(controlflag==1.0)
    {
        Common_part();
        adaptive_part();

        tau1=(Yp11*VF_p1+Yp12*VF_p2
              +Yp13*VF_p3)-VF_Fv1*rate_fv*ev1;

        if(dq1r>0)tau1+=VF_f1*dq1r+VF_g1;
        else
            tau1+=VF_f1*dq1r-VF_g1;

        tau2=(Yp22*VF_p2+Yp23*VF_p3)
              -VF_Fv2*rate_fv*ev2;
        if(dq2r>0)tau2+=VF_f2*dq2r+VF_g2;
        else
            tau2+=VF_f2*dq2r-VF_g2;
    }
    else if(controlflag==4.0)
    {
        Common_part();
        adaptive_part();

        tau1=(Yp11*VF_p1+Yp12*VF_p2
              +Yp13*VF_p3)-VF_Fv1*rate_fv*ev1;
        tau2=(Yp22*VF_p2+Yp23*VF_p3)
              -VF_Fv2*rate_fv*ev2;
    }
    else if(controlflag==2.0)
    {
        Common_part();
        LuGre_part();
        adaptive_part();
        tau1=(Yp11*VF_p1+Yp12*VF_p2+Yp13*VF_p3)
            -VF_Fv1*rate_fv*ev1;
        tau1=tau1+VF_beta31*dq1+VF_beta01*VF_z01
            -varphi1*VF_beta11*VF_z11;
        tau2=(Yp22*VF_p2+Yp23*VF_p3)
            -VF_Fv2*rate_fv*ev2;
        tau2=tau2+VF_beta32*dq2+VF_beta02*VF_z02
            -varphi2*VF_beta12*VF_z12;
    }
    else if(controlflag==8.0)
    {
        Common_part();
        LuGre_part();
        tau2=Yp22*p2+Yp23*p3-VF_Fv2*ev2+VF_beta32*dq2
            +VF_beta02*VF_z02-varphi2*VF_beta12*VF_z12;
        tau1=ddq1r*p1+ddq2r*p2+Yp13*p3 - VF_Fv1*ev1
            +VF_beta31*dq1+VF_beta01*VF_z01
            -varphi1*VF_beta11*VF_z11;
    }
    else if(controlflag==3.0)
    {
        Common_part();
        tau2=Yp22*p2+Yp23*p3 -VF_Fv2*ev2;
        tau1=ddq1r*p1+ddq2r*p2+Yp13*p3 -VF_Fv1*ev1;
    }
    else
    {
        tau1=0.0;
        tau2=0.0;
    }

    tau1=(tau1>tau1max)?tau1max:tau1;
    tau1=(tau1<-tau1max)?-tau1max:tau1;
    tau2=(tau2>tau2max)?tau2max:tau2;
    tau2=(tau2<-tau2max)?-tau2max:tau2;

    u1=(int) (tau1*t2c_1);
    u2=(int) (tau2*t2c_2);

    if (i==VI_PTS-1)
    {
        r1=qq1;
        r2=qq2;
        VF_CYCNUM--;

        VF_abs_err1=abs_err1;
        VF_abs_err2=abs_err2;
        abs_err1=0;
        abs_err2=0;

        iSave=(int)VF_csaveflag;

        if (iSave==100)
        {
            iSave=(int)VF_controlflag1;
            VF_controlflag=iSave;
            k=0;
            VF_CYCNUM=7;
            iSave=(int)VF_csaveflag1;
            VF_csaveflag=iSave;
        }

        if (VF_CYCNUM>0) i=-1;
        else
            i=VI_PTS+10;
    }

    i++;

    if(k<(unsigned long)0x07ff0)savedata();
  }
  else
  {
    olderr1=err1;
    olderr2=err2;
    err1=c2r*(float)(qq1-r1);
    err2=c2r*(float)(qq2-r2);
    derr1=(err1-olderr1)/Ts;
    derr2=(err2-olderr2)/Ts;
    serr1+=err1*Ts;serr2+=err2*Ts;
    oldq1=qq1;oldq2=qq2;

    tmp1=(kp1*err1+kd1*derr1+ki1*serr1);
    tmp2=(kp2*err2+kd2*derr2+ki2*serr2);

    tmp1=(tmp1>tau1max)?tau1max:tmp1;
    tmp1=(tmp1<-tau1max)?-tau1max:tmp1;
    tmp2=(tmp2>tau2max)?tau2max:tmp2;
    tmp2=(tmp2<-tau2max)?-tau2max:tmp2;

    u1=-(int)(tmp1*t2c_1);
    u2=-(int)(tmp2*t2c_2);
  }
}
else /*if(Host_Trigger==0.0)*/
{
    i=0;k=0;

    olderr1=err1;
    olderr2=err2;
    err1=c2r*(float)(qq1-ref1);
    err2=c2r*(float)(qq2-ref2);
    derr1=(err1-olderr1)/Ts;
    derr2=(err2-olderr2)/Ts;
    serr1+=err1*Ts;serr2+=err2*Ts;
    oldq1=qq1;oldq2=qq2;

    tmp1=(kp1*err1+kd1*derr1+ki1*serr1);
    tmp2=(kp2*err2+kd2*derr2+ki2*serr2);

    tmp1=(tmp1>tau1max)?tau1max:tmp1;
    tmp1=(tmp1<-tau1max)?-tau1max:tmp1;
    tmp2=(tmp2>tau2max)?tau2max:tmp2;
    tmp2=(tmp2<-tau2max)?-tau2max:tmp2;

    u1=-(int)(tmp1*t2c_1);
    u2=-(int)(tmp2*t2c_2);
}
m1:
display();
}

savedata()
{
/*int iSave;
iSave=(int)VF_csaveflag;*/

switch(iSave)
{
case 0:
    TF_output[k]=err1;      k++;
    TF_output[k]=err2;      k++;
    TF_output[k]=dq1;       k++;
    TF_output[k]=dq2;       k++;
    TF_output[k]=u1;        k++;
    TF_output[k]=u2;        k++;
    TF_output [k]=VF_z01;      k++;
    TF_output [k]=VF_z02;      k++;
    TF_output [k]=VF_beta02;   k++;
    TF_output [k]=VF_beta12;   k++;
    TF_output [k]=VF_beta32;   k++;
    TF_output [k]=VF_beta01;   k++;
    TF_output [k]=VF_beta11;   k++;
    TF_output [k]=VF_beta31;   k++;
    break;
case 1:
    TF_output [k]=dq1;         k++;
    TF_output [k]=dq2;         k++;
    break;
case 2:
    TF_output [k]=VF_beta02;   k++;
    TF_output [k]=VF_beta12;   k++;
    TF_output [k]=VF_beta32;   k++;
    break;
case 3:
    TF_output [k]=ddq1;        k++;
    TF_output [k]=ddq2;        k++;
    break;
case 4:
    TF_output [k]=VF_beta01;   k++;
    TF_output [k]=VF_beta11;   k++;
    TF_output [k]=VF_beta31;   k++;
    break;
case 5:
    TF_output [k]=err1;        k++;
    TF_output [k]=err2;        k++;
    break;
case 6:
    TF_output [k]=err1;        k++;
    TF_output [k]=err2;        k++;
    TF_output [k]=dq1;         k++;
    TF_output [k]=dq2;         k++;
    TF_output [k]=u1;           k++;
    TF_output [k]=u2;           k++;
    TF_output [k]=VF_p1;       k++;
    TF_output [k]=VF_p2;       k++;
    TF_output [k]=VF_p3;       k++;
    TF_output [k]=VF_f1;       k++;
    TF_output [k]=VF_f2;       k++;
    TF_output [k]=VF_g1;       k++;
    TF_output [k]=VF_g2;       k++;
    break;
case 7:
    TF_output [k]=VF_p1;       k++;
    TF_output [k]=VF_p2;       k++;
    TF_output [k]=VF_p3;       k++;
    break;
case 8:
    TF_output [k]=VF_f1;       k++;
    TF_output [k]=VF_f2;       k++;
    break;
case 9:
    TF_output [k]=VF_g1;       k++;
    TF_output [k]=VF_g2;       k++;
    break;
case 10:
    TF_output [k]=VF_f1;       k++;
    TF_output [k]=VF_g1;       k++;
    break;
case 11:
    TF_output [k]=VF_f2;       k++;
    TF_output [k]=VF_g2;       k++;
    break;
case 12:
    TF_output [k]=VF_beta02;    k++;
    TF_output [k]=VF_beta12;    k++;
    break;
case 13:
    TF_output[k]=VF_beta32;          k++;
    TF_output[k]=VF_beta01;          k++;
    break;
case 14:
    TF_output[k]=VF_beta11;          k++;
    TF_output[k]=VF_beta31;          k++;
    break;
case 15:
    TF_output[k]=VF_p1;              k++;
    TF_output[k]=VF_p2;              k++;
    break;
case 16:
    TF_output[k]=VF_p2;              k++;
    TF_output[k]=VF_p3;              k++;
    break;
case 17:
    TF_output[k]=VF_z01;              k++;
    TF_output[k]=VF_z11;              k++;
    break;
case 18:
    TF_output[k]=VF_z02;              k++;
    TF_output[k]=VF_z12;              k++;
    break;
default:
    break;
}
}

display()
{
    /*int iDisplay;*/
    iDisplay=(int)VF_display;

    switch (iDisplay)
    {
    case 0:
        User1=(float)err1*50;
        User2=(float)err2*50;
        break;
    case 1:
        User1=u1/t2c_1;
        User2=u2/t2c_2;
        break;
    case 2:
        User1=VF_z02;
        User2=VF_z12;
        break;
    case 3:
        User1=VF_z01;
        User2=VF_z11;
        break;
    case 4:
        User1=VF_beta02;
        User2=VF_beta12;
        break;
    case 5:
        User1=VF_beta02;
        User2=VF_beta32;
        break;
    case 6:
        User1=VF_beta12;
        User2=VF_beta32;
        break;
    case 7:
        User1=VF_beta01;
        User2=VF_beta11;
        break;
    case 8:
        User1=VF_beta01;
        User2=VF_beta31;
        break;
    case 9:
        User1=VF_beta11;
        User2=VF_beta31;
        break;
    case 10:
        User1=VF_p1;
        User2=VF_p2;
        break;
    case 11:
        User1=VF_p2;
        User2=VF_p3;
        break;
    case 12:
        User1=VF_p1;
        User2=VF_p3;
        break;
    case 13:
        User1=VF_f1;
        User2=VF_f2;
        break;
    case 14:
        User1=VF_g1;
        User2=VF_g2;
        break;
    case 15:
        User1=VF_f1;
        User2=VF_g1;
        break;
    case 16:
        User1=VF_f2;
        User2=VF_g2;
        break;
    case 17:
        User1=q1d;
        User2=q2d;
        break;
    case 18:
        User1=dq1d;
        User2=dq2d;
        break;
    case 19:
        User1=ddq1d;
        User2=ddq2d;
        break;
    default:
        break;
    }
}

pd_part()
{
    tau1=-(kp1*err1+kd1*derr1);
    tau2=-(kp2*err2+kd2*derr2);
}

pd_control()
{
    u1=-(int)((kp1*err1+kd1*derr1)*t2c_1);
    u2=-(int)((kp2*err2+kd2*derr2)*t2c_2);
}

Common_part()
{
    dq1r=dq1d-rate_fv*(VF_lamap1*err1+VF_lamai1*serr1);
    dq2r=dq2d-rate_fv*(VF_lamap2*err2+VF_lamai2*serr2);

    ddq1r=ddq1d-rate_fv*(VF_lamap1*derr1+VF_lamai1*err1);
    ddq2r=ddq2d-rate_fv*(VF_lamap2*derr2+VF_lamai2*err2);

    ev1=dq1-dq1r;
    ev2=dq2-dq2r;

    Yp13=c2*(2.0*ddq1r+ddq2r)-(dq2*dq1r+(dq1+dq2)*dq2r)*s2;
    Yp11=ddq1r; Yp12=ddq2r;
    Yp21=0;   Yp22=ddq1r+ddq2r;   Yp23=c2*ddq1r+s2*dq1*dq1r;
}

LuGre_part ()
{
    varphi1=fabs(dq1)/(Fc1+(Fs1-Fc1)*exp(-dq1*dq1*inv_vs1));
    VF_z01=VF_z01+(dq1-varphi1*VF_z01-ev1)*Ts;
    VF_z11=VF_z11+(dq1-varphi1*(VF_z11-ev1))*Ts;
    VF_beta01=VF_beta01-(VF_gamma01*ev1*VF_z01)*Ts;
    VF_beta11=VF_beta11+(VF_gamma11*ev1*varphi1*VF_z11)*Ts;
    VF_beta31=VF_beta31-(VF_gamma31*ev1*dq1r)*Ts;

    varphi2=fabs(dq2)/(Fc2+(Fs2-Fc2)*exp(-dq2*dq2*inv_vs2));
    VF_z02=VF_z02+(dq2-varphi2*VF_z02-ev2)*Ts;
    VF_z12=VF_z12+(dq2-varphi2*(VF_z12-ev2))*Ts;
    VF_beta02=VF_beta02-(VF_gamma02*ev2*VF_z02)*Ts;
    VF_beta12=VF_beta12+(VF_gamma12*ev2*varphi2*VF_z12)*Ts;
    VF_beta32=VF_beta32-(VF_gamma32*ev2*dq2r)*Ts;
}

adaptive_part ()
{
    tmp3=VF_gAmmap1*Yp11*ev1*Ts;
    VF_p1=VF_p1-tmp3;

    tmp3=VF_gAmmap2*(Yp12*ev1+Yp22*ev2)*Ts;
    VF_p2=VF_p2-tmp3;

    tmp3=VF_gAmmap3*(Yp13*ev1+Yp23*ev2)*Ts;
    VF_p3=VF_p3-tmp3;

    tmp3=VF_gAmmaf1*dq1r*ev1*Ts;
    VF_f1=VF_f1-tmp3;

    tmp3=VF_gAmmaf2*dq2r*ev2*Ts;
    VF_f2=VF_f2-tmp3;

    if(dq1r>0)tmp3=VF_gAmmag1*ev1*Ts;
    else
        tmp3=-VF_gAmmag1*ev1*Ts;
        VF_g1=VF_g1-tmp3;

    if(dq2r>0)tmp3=VF_gAmmag2*ev2*Ts;
    else
        tmp3=-VF_gAmmag2*ev2*Ts;

    VF_g2=VF_g2-tmp3;
}

