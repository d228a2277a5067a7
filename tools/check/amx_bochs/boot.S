# Boot sector for run.sh: real mode -> long mode (1 GB identity-mapped in 2 MB pages; BSS at
# 1 MB, the stack below 24 MB of the 32 the emulator has), XCR0
# with x87/SSE/AVX/AVX-512 and the AMX tile state, BSS cleared, then main() (payload.rs, read
# from the sectors after this one), then the Bochs shutdown port.
    .section .boot, "ax"
    .code16
    .globl _start
_start:
    cli
    xor %ax, %ax
    mov %ax, %ds
    mov %ax, %es
    mov %ax, %ss
    mov $0x7c00, %sp
    # Read the payload (LBA 1.., SECTORS of them) to 0x7e00 by int 13h extensions.
    mov $dap, %si
    mov $0x42, %ah
    int $0x13
    jc fail
    cli
    # A20 on (fast gate).
    in $0x92, %al
    or $2, %al
    out %al, $0x92
    # Page tables at 0x1000 (PML4), 0x2000 (PDPT), 0x3000 (PD): 1 GB in 2 MB pages.
    mov $0x1000, %di
    mov $0x3000, %cx
    xor %ax, %ax
    rep stosb
    movl $0x2003, 0x1000
    movl $0x3003, 0x2000
    xor %ebx, %ebx
    mov $0x3000, %di
1:  mov %ebx, %eax
    shl $21, %eax
    or $0x83, %eax
    mov %eax, (%di)
    movl $0, 4(%di)
    add $8, %di
    inc %ebx
    cmp $512, %ebx
    jne 1b
    # CR4: PAE, OSFXSR, OSXMMEXCPT, OSXSAVE.
    mov $((1<<5)|(1<<9)|(1<<10)|(1<<18)), %eax
    mov %eax, %cr4
    mov $0x1000, %eax
    mov %eax, %cr3
    mov $0xc0000080, %ecx
    rdmsr
    or $(1<<8), %eax
    wrmsr
    lgdtl gdtr
    mov %cr0, %eax
    and $~(1<<2), %eax
    or $((1<<31)|(1<<1)|1), %eax
    mov %eax, %cr0
    ljmpl $0x08, $long64
fail:
    mov $'F', %al
    out %al, $0xe9
    hlt
    .align 8
gdt:
    .quad 0
    .quad 0x00209a0000000000
    .quad 0x0000920000000000
gdtr:
    .word 23
    .long gdt
    .align 4
dap:
    .byte 16, 0
    .word SECTORS
    .word 0x7e00, 0
    .quad 1
    .org 510
    .byte 0x55, 0xaa

    .section .text.entry, "ax"
    .code64
long64:
    cli
    mov $0x10, %ax
    mov %ax, %ds
    mov %ax, %es
    mov %ax, %ss
    mov $0x1800000, %rsp
    # XCR0: x87, SSE, AVX, opmask/ZMM, XTILECFG, XTILEDATA.
    xor %ecx, %ecx
    mov $0x600e7, %eax
    xor %edx, %edx
    xsetbv
    lea __bss_start(%rip), %rdi
    lea __bss_end(%rip), %rcx
    sub %rdi, %rcx
    xor %eax, %eax
    rep stosb
    call main
    # Bochs shuts down on "Shutdown" written to port 0x8900.
    mov $0x8900, %dx
    lea shutdown(%rip), %rsi
    mov $8, %ecx
2:  lodsb
    out %al, %dx
    loop 2b
3:  hlt
    jmp 3b
shutdown:
    .ascii "Shutdown"
