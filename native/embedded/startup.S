/* Cortex-M startup for the replay image (mps2-an386 Cortex-M4F, mps2-an500 Cortex-M7): the vector
 * table, the FPU enabled, .data copied from its load address, .bss zeroed, main, then the
 * semihosting exit with main's status. A fault ends the run with status 1. */
    .syntax unified
    .thumb

    .section .isr_vector, "a", %progbits
    .align 2
    .global __isr_vector
__isr_vector:
    .word __stack_top            /* initial main stack pointer */
    .word Reset_Handler
    .rept 14                     /* NMI, HardFault, MemManage, BusFault, UsageFault, ..., SysTick */
    .word Fault_Handler
    .endr

    .text
    .thumb_func
    .global Reset_Handler
    .type Reset_Handler, %function
Reset_Handler:
    ldr r0, =0xE000ED88          /* CPACR: CP10 and CP11 full access (the FPU) */
    ldr r1, [r0]
    orr r1, r1, #(0xF << 20)
    str r1, [r0]
    dsb
    isb
    ldr r0, =__data_load
    ldr r1, =__data_start
    ldr r2, =__data_end
1:  cmp r1, r2
    bhs 2f
    ldr r3, [r0], #4
    str r3, [r1], #4
    b 1b
2:  ldr r1, =__bss_start
    ldr r2, =__bss_end
    movs r3, #0
3:  cmp r1, r2
    bhs 4f
    str r3, [r1], #4
    b 3b
4:  bl main
    bl mgl_board_exit
    b .
    .size Reset_Handler, . - Reset_Handler

    .thumb_func
    .global Fault_Handler
    .type Fault_Handler, %function
Fault_Handler:
    movs r0, #1
    bl mgl_board_exit
    b .
    .size Fault_Handler, . - Fault_Handler
