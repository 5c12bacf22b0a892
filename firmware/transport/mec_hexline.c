/* mec_hexline.c - contracts in mec_hexline.h. */
#include "mec_hexline.h"

#include <stdio.h>

static int hex_value(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

int mec_hexline_parse(const char *s, uint8_t *out, size_t cap)
{
    size_t n = 0u;
    while (s[0] != '\0' && s[0] != '\n' && s[0] != ' ') {
        const int hi = hex_value(s[0]);
        /* s[1] is at worst the terminating NUL, which hex_value refuses */
        const int lo = (hi < 0) ? -1 : hex_value(s[1]);
        if (lo < 0 || n >= cap) {
            return -1;
        }
        out[n++] = (uint8_t)((unsigned)hi * 16u + (unsigned)lo);
        s += 2;
    }
    return (int)n;
}

void mec_hexline_print(const uint8_t *p, size_t n)
{
    size_t i;
    for (i = 0u; i < n; ++i) {
        printf("%02x", (unsigned)p[i]);
    }
}
