/* QEMU's mps2-an386 (Cortex-M4): 4 MB of code memory at 0, 4 MB of RAM at 0x20000000.
 * For the lockstep check under QEMU only: QEMU loads every section where it runs, so .data
 * is linked and loaded in RAM (a real chip's startup would copy it from flash). */
ENTRY(Reset_Handler)
MEMORY
{
    CODE (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM  (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text*)
        *(.rodata*)
        KEEP(*(.init)) KEEP(*(.fini))
        . = ALIGN(4);
        __preinit_array_start = .; KEEP(*(.preinit_array)) __preinit_array_end = .;
        __init_array_start = .; KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array)) __init_array_end = .;
        __fini_array_start = .; KEEP(*(.fini_array)) __fini_array_end = .;
    } > CODE
    .ARM.exidx : { *(.ARM.exidx*) } > CODE
    .data : { *(.data*) } > RAM
    .bss (NOLOAD) : {
        __bss_start__ = .; *(.bss*) *(COMMON) . = ALIGN(8); __bss_end__ = .;
    } > RAM
    end = .; __end__ = .;
    __stack = ORIGIN(RAM) + LENGTH(RAM);
    _stack = __stack;
}
