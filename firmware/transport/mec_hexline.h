/*
 * mec_hexline.h - hex text framing of the host-side test programs (mec_proto_echo,
 * mec_link_robot), which exchange frames with the Python tests one line per frame.
 * Host only: the firmware images never use stdio.
 */
#ifndef MEC_HEXLINE_H
#define MEC_HEXLINE_H

#include <stddef.h>
#include <stdint.h>

/* Parses hex digit pairs from s up to a space, newline or end of string into out (at most cap
 * bytes). Returns the byte count, or -1 for an odd digit count, a non-hex character or more
 * than cap bytes. Cannot read past the terminating NUL. */
int mec_hexline_parse(const char *s, uint8_t *out, size_t cap);

/* Writes n bytes as lower-case hex pairs to stdout, without a separator or newline. */
void mec_hexline_print(const uint8_t *p, size_t n);

#endif /* MEC_HEXLINE_H */
