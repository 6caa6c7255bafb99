/* What the replay harness needs from where it runs: a file system (semihosting under QEMU, stdio on
 * the host), a free-running counter and an exit. A board's own firmware supplies instead its ADC,
 * PWM and timer interrupt (docs/embedded.md); these functions are only the harness's. */
#ifndef MGL_BOARD_H
#define MGL_BOARD_H

#include <stddef.h>
#include <stdint.h>

/** Open a file: mode 0 read, 1 write (binary). A handle >= 0, or -1. */
int mgl_board_open(const char *name, int mode);
/** Read or write n bytes; 0 when all were transferred, else nonzero. */
int mgl_board_read(int fd, void *buf, size_t n);
int mgl_board_write(int fd, const void *buf, size_t n);
void mgl_board_close(int fd);
/** A text line on the console (no formatting). */
void mgl_board_puts(const char *s);
/** A free-running down-counter (CMSDK APB timer 0 under QEMU: 25 MHz of virtual time; 0 on the
 *  host). Instructions are ticks / ticks-per-instruction under -icount (native/embedded/qemu.py). */
uint32_t mgl_board_ticks(void);
/** Fill the free stack below the caller's frame with a pattern; the bytes of it a later call
 *  overwrote, measured from there (the deepest stack since the paint; 0 on the host). */
void mgl_board_stack_paint(void);
size_t mgl_board_stack_used(void);
/** 1000 instructions that do nothing (the calibration of the counter); nothing on the host. */
void mgl_board_nop1000(void);

#endif
