/* hscara io: the parameter registry, scenario files (YAML), and the CSV / MAT writers.
 *
 * Layering: io depends on the core (plant, sim, experiment), never the
 * reverse. Nothing here runs inside a simulation step.
 *
 * The parameter registry is one static table that names every field of
 * hs_experiment_params: dotted key, type, place in the struct, unit, valid range and a
 * one-line description. The same table serves the YAML reader, `hscara params` (which
 * prints every key with its unit and description), `--set key=value` and every input
 * error message. Key naming:
 *   - dots follow the nesting of the YAML file: `plant.valve1.rated_flow_m3_s` is
 *       plant:
 *         valve1:
 *           rated_flow_m3_s: 0.000633
 *   - the SI unit ends the key's last component: _m, _s, _Pa, _rad, _rad_s, _kg, _m3_s,
 *     _N_m, ...; dimensionless keys have none. Values are SI as written (no conversion):
 *     angles in rad, pressures in Pa (supply and tank pressure are gauge, as read off a
 *     gauge; every pressure inside the model is absolute).
 *   - pairs of components are numbered from 1: valve1/valve2, actuator1/actuator2,
 *     arm.link1/arm.link2, control.joint1/control.joint2.
 *   - enums are strings (coil_mode: voltage | current), booleans true | false, points
 *     and other 2-vectors flow sequences [x, y], file names quoted strings ("cmd.csv",
 *     relative to the working directory).
 *
 * Scenario files are YAML mappings nested as above. Reading starts from the built-in
 * default experiment (hs_experiment_params_default); a top-level `base: NAME` starts from
 * the named preset instead (hs_experiment_preset). Every key present then overrides the
 * start value; keys not present keep it. `hscara params` prints the complete effective
 * scenario (every key, no `base`), which reads back to the identical parameters.
 *
 * Files are read with libyaml as one YAML document, within the limits of
 * hs_scenario_options (size, nodes after alias expansion, depth, anchors); a NUL
 * character (as a byte or as the escape "\0") is refused, and so is a second document.
 *
 * Errors (all HS_EINVAL / HS_EPARSE / HS_EIO with a message "<where>: <detail>"):
 * missing file; YAML syntax error (file:line:column); unknown key (with the nearest valid
 * key and the line); a value that is not of the key's type or outside its range (key,
 * value, unit and range named); a mapping where a value belongs and vice versa. */
#ifndef HSCARA_IO_H
#define HSCARA_IO_H

#include <stddef.h>
#include <stdio.h>

#include "hscara/common.h"
#include "hscara/experiment.h"
#include "hscara/version.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---------------------------------------------------------------- registry */

typedef enum hs_param_type {
  HS_PARAM_DOUBLE = 0, /* double */
  HS_PARAM_INT,        /* int */
  HS_PARAM_BOOL,       /* int or bool (size in hs_param_info.size): false | true */
  HS_PARAM_ENUM,       /* an int-sized C enum, written as one of its names */
  HS_PARAM_VEC2,       /* double[2], written [a, b]; the range applies to each entry */
  HS_PARAM_POINTS,     /* double[K][2] with an int count (count_offset), written
                          [[x, y], ...]; 1..K points; the range applies to each entry */
  HS_PARAM_STRING      /* char[size], NUL-terminated text (a file name); "" = none.
                          Printable characters only, valid UTF-8, shorter than size */
} hs_param_type;

/* Range flags: by default min and max are inclusive bounds. */
#define HS_PARAM_MIN_OPEN 1u  /* value > min */
#define HS_PARAM_MAX_OPEN 2u  /* value < max */

typedef struct hs_param_enum {
  const char *name;    /* as written in a scenario file */
  int value;           /* the C enum value */
} hs_param_enum;

typedef struct hs_param_info {
  const char *key;              /* dotted, e.g. "plant.valve1.rated_flow_m3_s" */
  hs_param_type type;
  size_t offset;                /* bytes into hs_experiment_params */
  size_t size;                  /* sizeof the field, checked against the type */
  const char *unit;             /* SI unit as a person writes it ("m^3/s"), "-" if none */
  double min, max;              /* valid range (see flags); ignored for enum and bool */
  unsigned flags;               /* HS_PARAM_MIN_OPEN | HS_PARAM_MAX_OPEN */
  const hs_param_enum *names;   /* HS_PARAM_ENUM: terminated by a NULL name */
  const char *doc;              /* one line */
  size_t count_offset;          /* HS_PARAM_POINTS: bytes to the int count of points */
  int min_count;                /* HS_PARAM_POINTS: fewest points accepted */
} hs_param_info;

/* The table, in the order of the scenario file (keys of one group are contiguous). */
int hs_param_count(void);
const hs_param_info *hs_param_at(int i);
/* 1 for the keys of the controller's own model (control.model.*). */
int hs_param_is_belief(const hs_param_info *info);
/* 1 where p leaves the key unset: a control.model.* value not given (NaN), which follows
 * the plant; such keys are not written and have no value of their own. */
int hs_param_is_unset(const hs_experiment_params *p, const hs_param_info *info);
/* NULL if key is not in the table. */
const hs_param_info *hs_param_find(const char *key);
/* The valid key (or key prefix, with as many dotted components as key has) nearest to
 * key by edit distance; a key that key is the start of wins ("rated_flow" finds
 * "rated_flow_m3_s"). Returns a pointer to a static buffer, or NULL when no key is within
 * a third of key's length in edits (a suggestion that far off would be noise). */
const char *hs_param_nearest(const char *key);

/* Parses text as the value of info and stores it in p. Message on error names the key,
 * the text, the unit and the valid range. where: prefix for the message ("--set",
 * "file.yaml:3:5"), may be NULL. */
int hs_param_parse(hs_experiment_params *p, const hs_param_info *info, const char *text,
                   const char *where, hs_error *err);
/* The value of info in p as scenario text (shortest decimal that reads back to the
 * same double). Returns the length written (snprintf semantics). */
int hs_param_format(const hs_experiment_params *p, const hs_param_info *info, char *buf,
                    size_t n);
/* Range as text, e.g. "(0, 1e+08]" or "voltage | current". */
void hs_param_range_text(const hs_param_info *info, char *buf, size_t n);

/* The registry's element API, for readers that see a pair or list value element by
 * element (the YAML reader). One number of a VEC2 / POINTS value, range-checked; elem
 * names it in the message ("[1][0]"). */
int hs_param_parse_element(const hs_param_info *info, const char *text, const char *elem,
                           const char *where, double *v, hs_error *err);
/* Stores count pairs as info's value (VEC2: exactly one; POINTS: min_count..capacity). */
int hs_param_store_pairs(hs_experiment_params *p, const hs_param_info *info,
                         const double (*v)[2], int count, const char *where, hs_error *err);
/* Pairs a VEC2 (1) or POINTS key holds; 0 for other types. */
int hs_param_points_capacity(const hs_param_info *info);

/* solver.method's key for m ("rk4", "heun", "ab3", "auto", "bdf", ...), NULL if m is no
 * method. */
const char *hs_solver_method_key(hs_sim_method m);

/* Applies one "dotted.key=value" override (`--set`). A section name ("plant") gets a
 * message listing its keys; a renamed or removed key one naming its replacement. */
int hs_param_set(hs_experiment_params *p, const char *assignment, hs_error *err);
/* The same with where as the messages' prefix (hs_param_set's is "--set"); NULL: none,
 * the message then starts with the key (the Python package's scenario[key] = value). */
int hs_param_set_where(hs_experiment_params *p, const char *assignment, const char *where,
                       hs_error *err);

/* The direct children of a section ("plant" -> "supply_pressure_Pa, ..., valve1.*, ...")
 * written to buf (may be NULL with n = 0); returns their number, 0 if group is no
 * section. */
int hs_param_group_children(const char *group, char *buf, size_t n);
/* "<where>: 'plant' is a section, not a key; its keys: ..." as HS_EINVAL. */
int hs_param_section_error(hs_error *err, const char *where, const char *group);

/* ---------------------------------------------------------------- format, migrations */

/* Version of the scenario file format. `hscara params` writes `format: N` at the top; a
 * file without it is read as format 0 (written before versions existed). A file of a
 * newer format than HS_SCENARIO_FORMAT is refused. Bump it when a key is renamed or
 * removed, and add the key to the migration table. */
#define HS_SCENARIO_FORMAT 1

/* A key that was renamed or removed. One table (hs_param_migrations) serves the scenario
 * reader and --set: a file older than `format` that uses old_key keeps working (the value
 * goes to new_key) or, for a removed key, fails with a message saying so; a file of
 * `format` or newer, and every --set, fails naming the replacement. */
typedef struct hs_param_migration {
  const char *old_key; /* full dotted key as older files wrote it */
  const char *new_key; /* its replacement; NULL if removed */
  int format;          /* first scenario format without old_key */
  const char *note;    /* one line: why, or what to use instead; may be NULL */
} hs_param_migration;
/* The built-in table, terminated by an entry with a NULL old_key. */
const hs_param_migration *hs_param_migrations(void);
const hs_param_migration *hs_param_migration_find(const hs_param_migration *table,
                                                  const char *key);
/* "<where>: 'old' was renamed to 'new' in scenario format N[: note]" as HS_EINVAL. */
int hs_param_migration_error(hs_error *err, const char *where, const hs_param_migration *m);

/* If msg starts with a key that the registry holds under a longer name (the plant's own
 * messages say "valve1.rated_flow_m3_s"; the registry says "plant.valve1..."), rewrites
 * it in place to the registry's name so that messages and scenario files agree. */
void hs_param_qualify_message(char *msg, size_t n);

/* ---------------------------------------------------------------- scenarios */

/* What a scenario input may be; beyond any of these it is refused (HS_EPARSE, or HS_EIO
 * for the reading limits) with a message naming the limit. The defaults allow any file a
 * person writes (a complete `hscara params` output is ~20 KB, ~400 nodes, depth 4) with
 * a wide margin, and refuse alias bombs, endless streams and devices. */
typedef struct hs_scenario_options {
  size_t max_bytes;   /* input size, files, pipes and stdin alike (1 MiB) */
  int max_nodes;      /* YAML nodes, counting every node reached through an alias (50,000) */
  int max_depth;      /* nesting of mappings and sequences (32) */
  int max_anchors;    /* &anchor definitions (256) */
  double wait_s;      /* pipe, FIFO or stdin: longest wait for the next byte, s (10) */
  const hs_param_migration *migrations; /* renamed/removed keys (hs_param_migrations()) */
} hs_scenario_options;
void hs_scenario_options_default(hs_scenario_options *opt);

/* Reads a scenario file into p (see the header comment for the rules). path "-" is the
 * standard input. A regular file, a pipe, a FIFO or a socket is read up to max_bytes;
 * a directory or a device is refused; a FIFO that no one writes to is refused after
 * wait_s. opt NULL: the defaults. */
int hs_scenario_read_file(const char *path, hs_experiment_params *p, hs_error *err);
int hs_scenario_read_file_opt(const char *path, const hs_scenario_options *opt,
                              hs_experiment_params *p, hs_error *err);
/* Same from a string; name is used in messages in place of a file name. */
int hs_scenario_read_string(const char *text, const char *name, hs_experiment_params *p,
                            hs_error *err);
/* Same from len bytes (a NUL among them is refused, as in a file). */
int hs_scenario_read_buffer(const char *text, size_t len, const char *name,
                            const hs_scenario_options *opt, hs_experiment_params *p,
                            hs_error *err);

/* Resolves a scenario argument: "-" reads the standard input (name "stdin"); an argument
 * that contains '/', ends in .yaml / .yml, or names an existing file that is not a
 * directory is read as a file; anything else must be a preset name, "default" included
 * (a directory of that name in the current one does not change that; a directory is
 * never a scenario file). NULL or "" gives the default experiment. name_out
 * (may be NULL) receives the scenario's name: the preset name, the file's base name
 * without extension, "stdin" or "default". */
int hs_scenario_resolve(const char *arg, hs_experiment_params *p, char *name_out,
                        size_t name_n, hs_error *err);

/* Writes the complete scenario (`format: HS_SCENARIO_FORMAT`, then every key, nested,
 * each with a comment giving unit, range and description). title: first comment line,
 * may be NULL. */
int hs_scenario_write(FILE *f, const hs_experiment_params *p, const char *title);

/* ---------------------------------------------------------------- writers */

/* A read-only view of a table of doubles: ncols columns (names, units, descriptions as
 * in experiment.h's record), nrows rows, value(i, j) at
 * data[i * row_stride + j * col_stride]. */
typedef struct hs_table {
  int ncols;
  long nrows;
  const hs_record_column *cols;
  const double *data;
  long row_stride, col_stride; /* in doubles */
} hs_table;

/* Every writer below writes to a temporary file in the destination's directory
 * (`.NAME.tmp-PID-N`) and renames it over path when everything, the close included,
 * succeeded: on any error (full disk, I/O error, broken pipe, a write the library
 * reports or a file that does not read back complete) it returns HS_EIO with the message
 * "PATH: write failed: REASON", and no file is left at path (an older file there stays
 * as it was) nor the temporary. The path "-" (where a writer accepts it) is standard
 * output: written as it goes, so a failure leaves what was already written. So are a
 * FIFO and a character device (or a symbolic link to one), /dev/stdout and /dev/fd/N:
 * written in place, never replaced. A symbolic link to a regular file stays; the file it
 * points to is replaced. A directory, a block device, a socket and a link to nothing are
 * refused (HS_EIO) before anything is written (docs/io.md, "Where an output goes"). */

/* CSV: one header line of column names, then one line a row, comma-separated, each value
 * in the shortest form that reads back (strtod) to the identical double
 * (hs_format_double). No provenance lines (hs_write_record_csv adds them). */
int hs_write_csv(const char *path, const hs_table *t, hs_error *err);

/* MATLAB MAT v5 (libmatio): one double column vector per column, a struct `units`
 * (field = column name, value = unit string), a struct `descriptions` likewise, and a
 * char row `scenario` (may be NULL: omitted) with the scenario text. matio does not
 * report write errors, so the file is read back and compared before it is renamed. */
int hs_write_mat(const char *path, const hs_table *t, const char *scenario, hs_error *err);

/* n bytes of text to path ("-": standard output), by the same atomic rule. */
int hs_write_text(const char *path, const char *text, size_t n, hs_error *err);

/* ---------------------------------------------------------------- provenance */

/* What made an output. Any field may be NULL: command falls back to the one given to
 * hs_provenance_set_command, date_utc to the current time; the others are omitted. */
typedef struct hs_provenance {
  const char *command;       /* the command line, e.g. "hscara run rig-p2 --set a=1" */
  const char *scenario_name; /* "line-conventional", a file's base name, ... */
  const char *scenario;      /* the complete effective scenario (hs_scenario_write text) */
  const char *date_utc;      /* "2026-12-16T07:12:03Z" */
} hs_provenance;

/* The git commit the library was configured from ("6a4c54b", "6a4c54b-dirty" with
 * uncommitted changes, "unknown" outside git); the version is hs_version()
 * (hscara/version.h). */
const char *hs_commit(void);
/* Records the process's command line (argv[0] shown as its base name; words quoted for a
 * POSIX shell where needed) for every output that does not name its own. */
void hs_provenance_set_command(int argc, char *const *argv);
const char *hs_provenance_command(void); /* "" if never set */
/* The current time as "YYYY-MM-DDTHH:MM:SSZ" (UTC) into buf (>= 21 bytes); with
 * SOURCE_DATE_EPOCH set (reproducible builds' convention) that time instead. */
void hs_provenance_now(char *buf, size_t n);
/* SHA-256 (FIPS 180-4) of n bytes as 64 lower-case hex digits and a NUL. */
void hs_sha256_hex(const void *data, size_t n, char hex[65]);

/* A simulation record with its provenance.
 * CSV (`hscara run` record, format "hscara-record 1"): comment lines, each starting with
 * '#', then the header row and the data rows as hs_write_csv writes them:
 *   # hscara-record 1
 *   # version: 0.2.0
 *   # commit: 6a4c54b
 *   # command: hscara run line-conventional --set control.joint1.kp=8
 *   # date_utc: 2026-12-16T07:12:03Z
 *   # scenario_name: line-conventional
 *   # units: t=s theta1=rad ... torque1=N_m      (column order; spaces in a unit as '_')
 *   # scenario_sha256: HEX                       (of the scenario text, as below)
 *   # scenario:
 *   #   plant:                                   (each line of the scenario text
 *   #     supply_pressure_Pa: 20700000            after "#   ")
 * pandas.read_csv(path, comment='#') loads the table; the scenario lines with their
 * first four characters removed are the scenario file that produced the run. Lines for
 * NULL fields are left out. path "-" is standard output.
 * MAT: as hs_write_mat, plus char rows hscara_version, hscara_commit, command, date_utc,
 * scenario_name and scenario. */
int hs_write_record_csv(const char *path, const hs_table *t, const hs_provenance *prov,
                        hs_error *err);
int hs_write_record_mat(const char *path, const hs_table *t, const hs_provenance *prov,
                        hs_error *err);

/* A run's summary in machine form: every metric of hscara/metrics.h in table order, with
 * its unit, and the provenance (version, commit, command, date, scenario name).
 * format "json": {"format": "hscara-summary 1", "hscara_version", "hscara_commit",
 *   "command", "date_utc", "scenario_name", "solver_method" (the method the run stepped
 *   with: solver.method's key, auto resolved), "metrics": {NAME: value, ...}, "units":
 *   {NAME: unit, ...}, "never": [NAME, ...]}; JSON has no inf or NaN, so a quantity that
 *   did not occur (+inf: never settled) or does not apply (NaN) is null, and the first
 *   kind is also listed in "never".
 * format "csv": '#' provenance lines (with "# solver_method: KEY"), then
 *   "metric,value,unit,description" and one row a
 *   metric (value exact, as hs_format_double writes it: inf, nan as such).
 * path "-" is standard output; otherwise written atomically. s->wall_time is the
 * caller's (0: real_time_factor and wall_time are NaN). */
int hs_write_summary(const char *path, const char *format, const hs_summary *s,
                     const hs_provenance *prov, hs_error *err);

/* The repeated cycle's figures beside the metrics (hs_write_summary_cycle): the cut RMS
 * of each cycle, the cycle from which on every cycle's cut RMS stays within a goal, and
 * the learning's and payload estimate's state at the end of the run (learn NULL or
 * learn->ilc and learn->rls 0: none). */
#define HS_SUMMARY_CUT_RMS_GOAL 1e-4 /* m, the learnt cycle's goal (docs/control.md) */
typedef struct hs_summary_cycle {
  int ncycles;                     /* traj.cycle.count; 0: not a cycle (nothing written) */
  const double *cut_rms;           /* m, ncycles values (NaN: no record row in the cut) */
  double cut_rms_goal;             /* m */
  int within_goal_from;            /* 1-based cycle from which on every cycle's cut RMS <=
                                      cut_rms_goal; 0 if the last one is not */
  const hs_loop_learn_info *learn; /* may be NULL */
  double payload_at_last_cycle;    /* kg, the estimate at the last cycle's start (rls) */
} hs_summary_cycle;
/* From the record: cut_rms[k] = the RMS cut error of cycle k (hs_record_cut_errors), and
 * the 1-based cycle from which on every one is <= goal (0: none). n: the cycles. */
int hs_summary_cycle_within(const double *cut_rms, int n, double goal);
/* hs_write_summary with, for a cycle (cyc != NULL, cyc->ncycles > 0), in json the objects
 * "cycle" {"count", "cut_rms_per_cycle_m": [...], "cut_rms_goal_m",
 * "cut_rms_within_goal_from_cycle"}, "ilc" {"cycles_learnt", "cycles_to_converge",
 * "last_error_rad", "last_change_rad"} and "rls" {"payload_estimate_kg", "updates",
 * "payload_at_last_cycle_kg", "final_relative_change", "plant_payload_kg"} (each only
 * when it applies; null for what does not occur); in csv the same as rows
 * cycle_cut_rms_1.., cycle_cut_rms_within_goal_from, ilc_*, rls_*. */
int hs_write_summary_cycle(const char *path, const char *format, const hs_summary *s,
                           const hs_summary_cycle *cyc, const hs_provenance *prov,
                           hs_error *err);

/* A CSV record written row by row (a stream that follows a running simulation): open
 * writes the provenance lines (prov may be NULL: none) and the header row; each
 * hs_csv_write_row writes one row of ncols values; hs_csv_close finishes the file (the
 * rename) and frees w; hs_csv_abort removes it and frees w. write_row returns -1 once a
 * write has failed (the error is reported by close). */
typedef struct hs_csv_writer hs_csv_writer;
int hs_csv_open(hs_csv_writer **w, const char *path, const hs_record_column *cols, int ncols,
                const hs_provenance *prov, hs_error *err);
int hs_csv_write_row(hs_csv_writer *w, const double *row);
/* Writes what is buffered (for a reader following a stream); -1 after an error. */
int hs_csv_flush(hs_csv_writer *w);
int hs_csv_close(hs_csv_writer *w, hs_error *err);
void hs_csv_abort(hs_csv_writer *w);

/* The shortest decimal text that strtod reads back to exactly v (Schubfach, R. Giulietti
 * 2020), in the manner of %g: "0.1", "20700000", "1e-05", "-1.2345678901234567e+300",
 * "-0"; "inf", "-inf", "nan" for the non-finite values. buf holds at least
 * HS_FORMAT_DOUBLE_MAX bytes; returns the length (without the NUL). */
#define HS_FORMAT_DOUBLE_MAX 32
int hs_format_double(double v, char *buf);

/* ---------------------------------------------------------------- temporaries */

/* Removes the temporary files of every output still being written by this process.
 * Async-signal-safe: for a program's own signal handler. */
void hs_io_remove_temporaries(void);
/* Installs handlers for SIGINT, SIGTERM and SIGHUP that remove those temporaries and
 * then let the signal take its default action (the process ends with that signal). A
 * signal that is not at its default disposition (ignored, or handled by the program) is
 * left alone. SIGKILL cannot be caught: after one, a `.NAME.tmp-PID-N` file may remain.
 * 0, or -1 if a handler could not be installed. */
int hs_io_install_signal_cleanup(void);

/* A record as a table view (no copy). */
void hs_record_table(const hs_record *r, hs_table *t);

#ifdef __cplusplus
}
#endif
#endif
