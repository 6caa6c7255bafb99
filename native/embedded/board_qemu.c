/* The harness's board under qemu-system-arm (mps2-an386, mps2-an500): ARM semihosting for the files,
 * the console, the command line and the exit; CMSDK APB timer 0 (0x40000000) as the counter; the
 * C library's system calls as stubs that fail (no heap: _sbrk refuses, so a malloc returns NULL). */
#include <errno.h>
#include <stdint.h>
#include <string.h>

#include "board.h"

/* ---- semihosting (ARM DUI 0471, "Semihosting operations") ----------------------------------- */
enum { SYS_OPEN = 0x01, SYS_CLOSE = 0x02, SYS_WRITE0 = 0x04, SYS_WRITE = 0x05, SYS_READ = 0x06,
       SYS_GET_CMDLINE = 0x15, SYS_EXIT = 0x18 };

static int semihost(int op, void *arg)
{
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

int mgl_board_open(const char *name, int mode)
{
    uintptr_t a[3];
    a[0] = (uintptr_t)name;
    a[1] = mode ? 5u : 1u;           /* "wb", "rb" */
    a[2] = strlen(name);
    return semihost(SYS_OPEN, a);
}

int mgl_board_read(int fd, void *buf, size_t n)
{
    uintptr_t a[3];
    a[0] = (uintptr_t)fd;
    a[1] = (uintptr_t)buf;
    a[2] = n;
    return semihost(SYS_READ, a) != 0;     /* the bytes not read */
}

int mgl_board_write(int fd, const void *buf, size_t n)
{
    uintptr_t a[3];
    a[0] = (uintptr_t)fd;
    a[1] = (uintptr_t)buf;
    a[2] = n;
    return semihost(SYS_WRITE, a) != 0;
}

void mgl_board_close(int fd)
{
    uintptr_t a = (uintptr_t)fd;
    (void)semihost(SYS_CLOSE, &a);
}

void mgl_board_puts(const char *s)
{
    (void)semihost(SYS_WRITE0, (void *)s);
    (void)semihost(SYS_WRITE0, "\n");
}

/* ---- the counter ------------------------------------------------------------------------------ */
#define TIMER0_CTRL   (*(volatile uint32_t *)0x40000000u)
#define TIMER0_VALUE  (*(volatile uint32_t *)0x40000004u)
#define TIMER0_RELOAD (*(volatile uint32_t *)0x40000008u)

uint32_t mgl_board_ticks(void) { return TIMER0_VALUE; }

__attribute__((noinline)) void mgl_board_nop1000(void)
{
    __asm__ volatile(".rept 1000\n\tnop\n\t.endr");
}

/* ---- the stack's high-water mark ---------------------------------------------------------------- */
extern uint32_t __stack_limit[];     /* the bottom of the main stack (mps2-common.ld) */
#define PAINT 0xa5a5a5a5u
static uint32_t *paint_top;

__attribute__((noinline)) void mgl_board_stack_paint(void)
{
    uintptr_t sp;
    uint32_t *p;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    paint_top = (uint32_t *)((sp - 64u) & ~(uintptr_t)3);   /* below this frame, with a margin */
    for (p = __stack_limit; p < paint_top; p++) *p = PAINT;
}

size_t mgl_board_stack_used(void)
{
    const uint32_t *p = __stack_limit;
    while (p < paint_top && *p == PAINT) p++;
    return (size_t)((const char *)paint_top - (const char *)p);
}

/* ---- the exit --------------------------------------------------------------------------------- */
void mgl_board_exit(int status)
{
    /* ADP_Stopped_ApplicationExit (exit status 0), else ADP_Stopped_RunTimeErrorUnknown (1) */
    for (;;) (void)semihost(SYS_EXIT, (void *)(uintptr_t)(status == 0 ? 0x20026u : 0x20023u));
}

/* ---- the C library's system calls: none is served (the law calls none; a stub that fails keeps
 * the link honest: the budgets' nm lists what pulls them in) ---------------------------------- */
void *_sbrk(ptrdiff_t incr) { (void)incr; errno = ENOMEM; return (void *)-1; }
int _write(int fd, const char *buf, int n) { (void)fd; (void)buf; (void)n; errno = ENOSYS; return -1; }
int _read(int fd, char *buf, int n) { (void)fd; (void)buf; (void)n; errno = ENOSYS; return -1; }
int _close(int fd) { (void)fd; return -1; }
int _lseek(int fd, int off, int whence) { (void)fd; (void)off; (void)whence; return -1; }
int _fstat(int fd, void *st) { (void)fd; (void)st; return -1; }
int _isatty(int fd) { (void)fd; return 0; }
int _getpid(void) { return 1; }
int _kill(int pid, int sig) { (void)pid; (void)sig; errno = ENOSYS; return -1; }
void _exit(int status) { mgl_board_exit(status); }

/* ---- main: the command line from semihosting, split at spaces --------------------------------- */
int mgl_harness_main(int argc, char **argv);

static char cmdline[256];

int main(void)
{
    char *argv[8];
    int argc = 0;
    uintptr_t a[2];
    char *p;
    TIMER0_CTRL = 0u;
    TIMER0_RELOAD = 0xffffffffu;
    TIMER0_VALUE = 0xffffffffu;
    TIMER0_CTRL = 1u;
    a[0] = (uintptr_t)cmdline;
    a[1] = sizeof cmdline - 1u;
    if (semihost(SYS_GET_CMDLINE, a) != 0) return 2;
    for (p = cmdline; *p && argc < 8; ) {
        while (*p == ' ') *p++ = '\0';
        if (!*p) break;
        argv[argc++] = p;
        while (*p && *p != ' ') p++;
    }
    return mgl_harness_main(argc, argv);
}
