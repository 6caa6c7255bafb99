/* The harness's board on the host: stdio files, no counter. */
#include <stdio.h>

#include "board.h"

static FILE *files[4];

int mgl_board_open(const char *name, int mode)
{
    int k;
    for (k = 0; k < 4; k++)
        if (!files[k]) {
            files[k] = fopen(name, mode ? "wb" : "rb");
            return files[k] ? k : -1;
        }
    return -1;
}

int mgl_board_read(int fd, void *buf, size_t n) { return fread(buf, 1, n, files[fd]) != n; }

int mgl_board_write(int fd, const void *buf, size_t n) { return fwrite(buf, 1, n, files[fd]) != n; }

void mgl_board_close(int fd)
{
    fclose(files[fd]);
    files[fd] = NULL;
}

void mgl_board_puts(const char *s) { fputs(s, stderr); fputc('\n', stderr); }

uint32_t mgl_board_ticks(void) { return 0u; }

void mgl_board_nop1000(void) { }

void mgl_board_stack_paint(void) { }

size_t mgl_board_stack_used(void) { return 0u; }

int mgl_harness_main(int argc, char **argv);

int main(int argc, char **argv) { return mgl_harness_main(argc, argv); }
