/* hscara command-line tool: the subcommand table and helpers shared by subcommands.
 *
 * Adding a subcommand: one file src/cli/cmd_NAME.c defining `const hs_cli_command
 * hs_cmd_NAME`, one declaration below and one row in main.c's table.
 *
 * Exit codes: 0 success; 1 the simulation failed (NaN, divergence, solver); 2 usage and
 * input errors (bad option, scenario file, parameter value) and I/O errors (an output
 * that cannot be written, stdout included: main checks it after every command).
 * Errors go to stderr as "hscara: <what>: <where>: <detail>".
 *
 * Flags mean the same in every command: -q/--quiet prints nothing but errors (no
 * progress, no summary; the command's files are still written); -o/--output is where
 * the output goes: a directory where the command writes several files, a file where it
 * writes one, "-" for standard output where that makes sense; -s/--set KEY=VALUE
 * overrides a scenario key; -h/--help. */
#ifndef HSCARA_CLI_H
#define HSCARA_CLI_H

#include "hscara/io.h"

/* The project version (CMakeLists.txt project(... VERSION), via hscara/version.h). */
#include "hscara/version.h"
#define HS_CLI_VERSION HS_VERSION_STRING

enum { HS_EXIT_OK = 0, HS_EXIT_SIM = 1, HS_EXIT_USAGE = 2 };

typedef struct hs_cli_command {
  const char *name;
  const char *summary;   /* one line for `hscara --help` */
  const char *usage;     /* full text for `hscara NAME --help` */
  int (*main)(int argc, char **argv); /* argv[0] is the command name */
} hs_cli_command;

extern const hs_cli_command hs_cmd_run;
extern const hs_cli_command hs_cmd_params;
extern const hs_cli_command hs_cmd_list;
extern const hs_cli_command hs_cmd_reproduce;
extern const hs_cli_command hs_cmd_linearize;
extern const hs_cli_command hs_cmd_report;
extern const hs_cli_command hs_cmd_plot;
extern const hs_cli_command hs_cmd_fmu;
/* The HTML report of a finished run in dir/index.html (cmd_report.c; also run --report):
 * wall time in s (for the real-time factor), max_rows 0 for the default; quiet: no line
 * on stdout. */
int hs_cli_report_run(const char *dir, const char *name, const hs_experiment_params *p,
                      const hs_experiment *e, double wall, long max_rows, int quiet);
extern const hs_cli_command hs_cmd_plan;
extern const hs_cli_command hs_cmd_compare;
extern const hs_cli_command hs_cmd_sweep;
extern const hs_cli_command hs_cmd_results;
extern const hs_cli_command hs_cmd_optimize;
extern const hs_cli_command hs_cmd_rt;

/* Prints "hscara: what: detail" to stderr. */
void hs_cli_error(const char *what, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

/* ---- option parsing: getopt_long's rules (no getopt itself: C11 without POSIX
 * extensions, and the same rules for every subcommand): options and words in any order;
 * "--" ends the options; "-" is a word (stdin or stdout); long options as --name VALUE
 * or --name=VALUE, abbreviated to any unambiguous start (--out); short options as
 * -x VALUE or -xVALUE, bundled (-qo DIR, -qoDIR). ---- */
typedef struct hs_cli_option {
  const char *name;      /* long name without "--" */
  char short_name;       /* 0 if none */
  int has_arg;           /* 1: takes a value (--name VALUE, --name=VALUE, -x VALUE) */
  int id;                /* returned by hs_cli_next, > 0 */
} hs_cli_option;

typedef struct hs_cli_parser {
  int argc;
  char **argv;
  int i;                 /* next argument */
  int only_positional;   /* after "--" */
  const char *cmd;       /* for messages */
} hs_cli_parser;

#define HS_CLI_POSITIONAL 0
#define HS_CLI_END (-1)
#define HS_CLI_BAD (-2)
/* Next argument: an option id (> 0) with *arg its value (or NULL), HS_CLI_POSITIONAL
 * with *arg the word, HS_CLI_END, or HS_CLI_BAD after printing the error. "-h" and
 * "--help" are always option id 'h'. */
int hs_cli_next(hs_cli_parser *p, const hs_cli_option *opts, const char **arg);

/* The scenario options shared by run and params: a positional SCENARIO|NAME and any
 * number of --set key=value. */
typedef struct hs_cli_scenario {
  const char *scenario;  /* NULL: the default */
  const char **sets;     /* argv pointers */
  int nsets;
} hs_cli_scenario;

/* Takes the scenario arguments a subcommand's parser returned: a positional word (the
 * scenario) or the value of --set (set_id). Returns 1 if taken, 0 if not a scenario
 * argument, -1 after printing an error (a second scenario). */
int hs_cli_scenario_arg(hs_cli_scenario *sc, const char *cmd, int id, int set_id,
                        const char *arg);

/* Loads the scenario (file, preset, "default" or "-" for standard input) and applies the
 * overrides in order. Prints the error and returns HS_EXIT_USAGE on failure. name:
 * scenario name ("stdin" for "-"). */
int hs_cli_load(const char *cmd, const hs_cli_scenario *sc, hs_experiment_params *p, char *name,
                size_t name_n);

/* The complete effective scenario as `hscara params` prints it (malloc'd; NULL if out of
 * memory). */
char *hs_cli_scenario_text(const hs_experiment_params *p);

/* Output paths: the directory part of a file path ("." for a bare name, "/" for one in
 * the root). */
void hs_cli_dir_of(const char *path, char *dir, size_t n);
/* The options of run and rt that name their outputs: --summary FMT (json or csv, or NULL),
 * --summary-file PATH (not empty) and --name NAME (NULL, or a file name without '/', not
 * "." or ".."); 0, or -1 after the error message. */
int hs_cli_check_summary_name(const char *cmd, const char *summary_fmt,
                              const char *summary_path, const char *base_name);

/* Study commands (cmd_sweep.c): the metrics table as text; an integer option value in
 * [lo, hi] (prints the error and returns -1 otherwise). */
#include <stdio.h>
void hs_cli_print_metrics(FILE *f);
int hs_cli_parse_count(const char *cmd, const char *opt, const char *arg, long lo, long hi,
                       long *out);

#endif
