/*
 * The seed's Rpl.c (thesis Appendix A.2): Upload_Table1() and
 * read_parameter(), transcribed from the listing as tests/seed/servo_seed.c
 * was, for the tests to compare the project's lab-file readers and writers
 * against.  Only the OCR damage is repaired ('(' and ')' for '{' and '}',
 * a stray 'l' for '1', the split format strings); the arithmetic, the loops
 * and their quirks are the seed's:
 *   - Upload_Table1() writes 6*(nPts-1) records whatever was saved, reading
 *     TF_output (and past it) word by word; save mode 6 has no branch, so it
 *     writes nothing; the mode-0 branch prints tf7/t2c_1 and tf8/t2c_2.
 *   - read_parameter() first empties aaact.c, then scans addresss.c token by
 *     token; at the end of the file fscanf leaves the last token in place, so
 *     a trailing declaration without a value gets atof() of a stale token.
 * Stand-ins for the lab PC's world, each marked EMULATOR:
 *   - GetFloat()/PutFloat() work on a firmware memory image the test hands
 *     in (words from the firmware's base address); an address outside it
 *     reads 0.0 (the DSP's RAM past the map, taken as cleared);
 *   - the c:\robot\zhu\ paths are file names the test gives;
 *   - printf() to the screen and zWait_for() are left out.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define DUAL 0
#define Ts 0.002 /* Rpl.c's Ts: a double constant */

/* Rpl.c's globals that these two functions use */
int nPts = 2000;
int nStayPts = 00;
int CYC_NUM_forsave = 0;
float t2c_1 = 8.3551, t2c_2 = 51.75;
unsigned long li, lj;
float tmp1, tmp2;

unsigned long addr_TF_output, addr_VF_csaveflag;
unsigned long addr_TF_q1, addr_TF_q2, addr_TF_dq1, addr_TF_dq2, addr_TF_ddq1, addr_TF_ddq2;

/* EMULATOR: the dual-port memory */
static const float *seed_memory;
static unsigned long seed_base, seed_words;
static unsigned long *put_addresses;
static float *put_values;
static int put_count, put_max;

void seed_set_memory(const float *words, unsigned long base, unsigned long count)
{
    seed_memory = words;
    seed_base = base;
    seed_words = count;
}

void seed_set_put_buffer(unsigned long *addresses, float *values, int max)
{
    put_addresses = addresses;
    put_values = values;
    put_count = 0;
    put_max = max;
}

int seed_put_count(void) { return put_count; }

static float GetFloat(unsigned long addr, int dual)
{
    (void)dual;
    if (addr < seed_base || addr - seed_base >= seed_words)
        return 0.0f;
    return seed_memory[addr - seed_base];
}

static void PutFloat(unsigned long addr, int dual, float value)
{
    (void)dual;
    if (put_count < put_max) {
        put_addresses[put_count] = addr;
        put_values[put_count] = value;
    }
    put_count++;
}

/* EMULATOR: the file names of c:\robot\zhu\aaaref.c, aaact.c, addresss.c */
static const char *path_aaaref, *path_aaact, *path_addresss;

void seed_set_paths(const char *aaaref, const char *aaact, const char *addresss)
{
    path_aaaref = aaaref;
    path_aaact = aaact;
    path_addresss = addresss;
}

void Upload_Table1(char *astr)
{
    FILE *fn, *fn1;
    float tf1, tf2, tf3, tf4, tf5, tf6, tf7, tf8, tf9;
    float tf10, tf11, tf12, tf13, tf14, tf15, tf16;
    int i, j;
    (void)tf15; (void)tf16; (void)j;

    fn = fopen(path_aaaref, "w");

    if (*astr == 0) fn1 = fopen(path_aaact, "w");
    else
        fn1 = fopen(astr, "w");

    if ((fn1 != NULL) && (fn != NULL))
    {
        lj = addr_TF_output;

        for (li = 0; li < (unsigned long)6 * (nPts - 1); li++)
        {
            /*lj=li*(unsigned long)13;*/
            if (li > 0x7fff) break;
            tmp1 = GetFloat(addr_VF_csaveflag, DUAL);
            if (tmp1 == 0.0)
            {
                tf1 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); err1*/
                tf2 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); err2*/
                tf3 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); dq1*/
                tf4 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); dq2*/
                tf5 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); u1*/
                tf6 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); u2*/
                tf7 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); z01*/
                tf8 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); z02*/
                tf9 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); beta02*/
                tf10 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); beta12*/
                tf11 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); beta32*/
                tf12 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); beta01*/
                tf13 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); beta11*/
                if (tmp1 == 0.0)
                {
                    tf14 = GetFloat((unsigned long)lj, DUAL);
                    lj += (unsigned long)1; /*zdelay(); beta31*/
                    fprintf(fn1, "%g %g %g %g %g %g %g %g %g %g %g %g %g %g %g\n", (float)li * Ts, tf1, tf2, tf3,
                            tf4, tf5, tf6, tf7 / t2c_1, tf8 / t2c_2, tf9, tf10, tf11, tf12, tf13, tf14);
                }
                else
                {
                    fprintf(fn1, "%g %g %g %g %g %g %g %g %g %g %g %g %g %g\n", (float)li * Ts, tf1, tf2, tf3, tf4,
                            tf5, tf6, tf7 / t2c_1, tf8 / t2c_2, tf9, tf10, tf11, tf12, tf13);
                }
            }
            else if ((tmp1 == 1.0) || (tmp1 == 3.0) || (tmp1 == 5.0) || ((tmp1 > 7.0) && (tmp1 < 18.1)))
            {
                tf1 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); err2*/
                tf2 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1; /*zdelay(); dq2*/
                fprintf(fn1, "%g %g %g\n", (float)li * Ts, tf1, tf2);
            }
            else if ((tmp1 == 2.0) || (tmp1 == 4.0) || (tmp1 == 7.0))
            {
                tf1 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1;
                tf2 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1;
                tf3 = GetFloat((unsigned long)lj, DUAL);
                lj += (unsigned long)1;
                fprintf(fn1, "%g %g %g %g\n", (float)li * Ts, tf1, tf2, tf3);
            }
        }

        for (i = 0; i < (nPts + nStayPts); i++)
        {
            tf1 = GetFloat(addr_TF_q1 + i, DUAL);
            tf2 = GetFloat(addr_TF_q2 + i, DUAL);
            tf3 = GetFloat(addr_TF_dq1 + i, DUAL);
            tf4 = GetFloat(addr_TF_dq2 + i, DUAL);
            tf5 = GetFloat(addr_TF_ddq1 + i, DUAL);
            tf6 = GetFloat(addr_TF_ddq2 + i, DUAL);
            fprintf(fn, "%g %g %g %g %g %g %g\n", (float)i * Ts, tf1, tf2, tf3, tf4, tf5, tf6);
        }
    }

    if (fn) fclose(fn);   /* EMULATOR: the seed closes both unconditionally */
    if (fn1) fclose(fn1);
}

void read_parameter(void)
{
    char stra1[256] = ""; /* EMULATOR: the seed's char *stra1="" is a literal it writes into */
    char stra2[256] = "";
    unsigned long li1, li2;
    FILE *fn;

    fn = fopen(path_aaact, "w");
    if (fn) fclose(fn);

    fn = fopen(path_addresss, "r");
    if (fn == NULL) return;
    while (!feof(fn))
    {
        fscanf(fn, "%255s", stra1);
        if (strchr(stra1, '_')) strcpy(stra2, stra1);
        if (strstr(stra1, "="))
        {
            fseek(fn, 3, SEEK_CUR);
            fscanf(fn, "%04lx", &li1);
            fscanf(fn, "%04lx", &li2);

            li1 = (li1 << 16) + (li2 & 0xffff);

            fscanf(fn, "%255s", stra1);

            if (!feof(fn))
            {
                fscanf(fn, "%255s", stra1);
                if (!strstr(stra1, "unsigned"))
                {
                    tmp1 = atof(stra1);
                    PutFloat(li1, DUAL, tmp1);
                }
            }
        }
    }
    fclose(fn);
}
