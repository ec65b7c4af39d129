/* Text from a file, a study or a database on one line of an output (private to the
 * libraries): every control character (below 0x20, and DEL) becomes '?', as in a run
 * record's provenance header, so that a newline in a study's name or a key's level can
 * never start a line of its own (a fake CSV header or row, a terminal escape). */
#ifndef HSCARA_IO_LINE_TEXT_H
#define HSCARA_IO_LINE_TEXT_H

#include <stddef.h>
#include <stdio.h>

/* s[0..n) into out[0..n), control characters as '?'. */
void hs_line_copy(char *out, const char *s, size_t n);
/* s on f as one line's text (no newline added). */
void hs_fput_line(FILE *f, const char *s);
/* s as one CSV field: one line's text, in double quotes (a quote inside doubled) when it
 * holds a comma or a quote (RFC 4180). */
void hs_fput_csv_field(FILE *f, const char *s);

#endif
