/* The report pages' common writer (private to src/report): one HTML file with its style,
 * the page's data as one JSON object in <script id="hs-data">, the plotting library with
 * its licence and the page's scripts, all inline. A page is written as
 *   hs_page_open(f, title, generator);   then the data's fields, "key":value,...
 *   hs_page_close(f, kind);              the library's fields, the scripts, the end
 * The run page's data is report.c's, the study page's study_page.c's. */
#ifndef HSCARA_REPORT_PAGE_H
#define HSCARA_REPORT_PAGE_H

#include <stdio.h>

#include "report/report.h"

/* A JSON string (NULL as ""); '<', '>' and '&' escaped so that no text can end the
 * element that holds the data. */
void hs_page_str(FILE *f, const char *s);
/* A JSON number, %.9g; null for NaN and infinities. */
void hs_page_num(FILE *f, double v);
/* "k": */
void hs_page_key(FILE *f, const char *k);

void hs_page_open(FILE *f, const char *title, const char *generator);
/* Returns 0, or -1 when the stream has an error. */
int hs_page_close(FILE *f, hs_report_kind kind);

/* The study page (study_page.c): in->study's data, then hs_page_close. */
int hs_report_study_page(FILE *f, const hs_report_input *in);

#endif
