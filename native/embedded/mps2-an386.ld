/* mps2-an386 (Cortex-M4F) as qemu-system-arm 7.2 maps it: ZBT SSRAM1 at 0 (code), ZBT SSRAM 2&3
 * at 0x20000000 (data). The image's budgets are measured (native/embedded/budgets.py), not set
 * here: a board's script gives its part's flash and RAM. */
MEMORY
{
    FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 4M
    RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 4M
}
STACK_SIZE = 64K;
INCLUDE mps2-common.ld
