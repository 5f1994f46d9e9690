/* The vector table and reset of the QEMU lockstep program (mps2-an386, Cortex-M4): the
 * core takes its stack and reset address from here; newlib's semihosting start-up
 * (rdimon's _start: .bss, the command line, main, exit) does the rest. Not for a chip. */
#include <stdint.h>

extern uint32_t __stack;
extern void _start(void);

void Reset_Handler(void);
void Default_Handler(void);

void Reset_Handler(void) { _start(); }

void Default_Handler(void)
{
    for (;;) {
    }
}

__attribute__((section(".vectors"), used)) static const void *const vectors[16] = {
    &__stack,        Reset_Handler,   Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, 0,
    0,               0,               0,               Default_Handler,
    Default_Handler, 0,               Default_Handler, Default_Handler,
};
