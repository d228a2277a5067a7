ENTRY(_start)
SECTIONS {
  . = 0x7c00;
  .boot : { boot.o(.boot) }
  . = 0x7e00;
  .text : { *(.text.entry) *(.text*) }
  .rodata : { *(.rodata*) *(.data.rel.ro*) *(.got*) }
  .data : { *(.data*) }
  /* Above the first MB (the BIOS, VGA memory and ROMs live below it). */
  .bss 0x100000 (NOLOAD) : { __bss_start = .; *(.bss*) *(COMMON) __bss_end = .; }
  /DISCARD/ : { *(.note*) *(.comment) *(.eh_frame) }
}
