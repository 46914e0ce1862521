/* Stand-in for the lab's <cntrl.h>: the run-time executive's variables as the
 * emulator types them (firmware/servo_vars.h). */
#include <stdint.h>
extern int32_t pos1, pos2, u1, u2;
extern float ref1, ref2, Host_Trigger, User1, User2;
extern float User_Data[8];
