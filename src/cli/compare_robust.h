/* hscara compare --robustness (compare_robust.c): the robustness section of compare.md. */
#ifndef HSCARA_CLI_COMPARE_ROBUST_H
#define HSCARA_CLI_COMPARE_ROBUST_H

#include <stdio.h>

#include "cli.h"

typedef struct hs_robust_input {
  const char *path;  /* a study file, or a results database (*.db) */
  int is_db;
  char name[128];    /* the study's name (study files) */
  char db[4096];     /* the database read */
} hs_robust_input;

/* Before anything runs: each study file reads (not an optimisation), each database loads.
 * HS_EXIT_OK or HS_EXIT_USAGE (the message names the file). */
int hs_robust_check(hs_robust_input *in, int n);
/* Each study file swept into dir/NAME.db, made anew (the numbers of this build, none
 * reused from an earlier run), jobs worker processes (0: one per processor). */
int hs_robust_run(hs_robust_input *in, int n, const char *dir, int jobs, int quiet);
/* The section "## Robustness" (the table, then the messages of cases that failed), its
 * body marked as the generated block "robustness" made by command cmd. */
int hs_robust_section(FILE *f, const hs_robust_input *in, int n, const char *cmd);

/* compare_doc.c: the generated blocks of gen ("comparison", "robustness") put in place
 * of the same blocks of the Markdown file doc_path, written atomically. Every block gen
 * has must be in the file. HS_EXIT_OK or HS_EXIT_USAGE (said). */
int hs_compare_update_doc(const char *doc_path, const char *gen, size_t gen_len);
/* Before anything runs: doc_path reads and has the blocks that will be generated. */
int hs_compare_check_doc(const char *doc_path, int comparison, int robustness);

#endif
