/* Helpers shared by the subcommands: messages, option parsing, scenario loading. */
#define _POSIX_C_SOURCE 200809L
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "hscara/handles.h"

void hs_cli_error(const char *what, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  fprintf(stderr, "hscara: %s: ", what);
  vfprintf(stderr, fmt, ap);
  fputc('\n', stderr);
  va_end(ap);
}

static const hs_cli_option help_option = {"help", 'h', 0, 'h'};

/* An exact long name, else the one option that name is the start of (getopt_long's
 * abbreviations); NULL and *ambiguous set when several are. */
static const hs_cli_option *find_long(const hs_cli_option *opts, const char *name, size_t len,
                                      int *ambiguous) {
  *ambiguous = 0;
  if (len == 0) return NULL;
  const hs_cli_option *hit = NULL;
  int nhits = 0;
  for (int pass = 0; pass < 2; ++pass) { /* pass 0: exact; pass 1: prefixes */
    const hs_cli_option *o = &help_option;
    for (int k = -1; k < 0 || (opts && opts[k].name); ++k) {
      o = k < 0 ? &help_option : &opts[k];
      const size_t n = strlen(o->name);
      if (pass == 0 ? n == len && strncmp(o->name, name, len) == 0
                    : n > len && strncmp(o->name, name, len) == 0) {
        if (pass == 0) return o;
        if (hit != o) ++nhits;
        hit = o;
      }
    }
  }
  if (nhits > 1) {
    *ambiguous = 1;
    return NULL;
  }
  return hit;
}

static const hs_cli_option *find_short(const hs_cli_option *opts, char c) {
  if (c == 'h') return &help_option;
  for (const hs_cli_option *o = opts; o && o->name; ++o)
    if (o->short_name == c) return o;
  return NULL;
}

/* The rest of a bundle of short options ("-qo DIR": after -q, "o" is still to come).
 * One parser at a time uses the command line, so the position is kept here rather than
 * in hs_cli_parser, whose layout subcommands initialise positionally. */
static struct {
  const hs_cli_parser *p;
  int i;            /* p->i when the rest was left */
  const char *rest; /* characters after the last option taken */
} g_bundle;

static int take_value(hs_cli_parser *p, const hs_cli_option *o, const char *inline_val,
                      const char **arg, int is_short) {
  if (inline_val) {
    *arg = inline_val;
  } else if (p->i < p->argc) {
    *arg = p->argv[p->i++];
  } else {
    if (is_short) hs_cli_error(p->cmd, "option -%c (--%s) needs a value", o->short_name, o->name);
    else hs_cli_error(p->cmd, "option --%s needs a value", o->name);
    return HS_CLI_BAD;
  }
  return o->id;
}

/* One short option at s[0] of a bundle; the rest of the bundle is kept for next time. */
static int next_short(hs_cli_parser *p, const hs_cli_option *opts, const char *s,
                      const char **arg) {
  g_bundle.p = NULL;
  const hs_cli_option *o = find_short(opts, s[0]);
  if (!o) {
    hs_cli_error(p->cmd, "unknown option '-%c' (see hscara %s --help)", s[0], p->cmd);
    return HS_CLI_BAD;
  }
  if (o->has_arg) return take_value(p, o, s[1] ? s + 1 : NULL, arg, 1); /* -oDIR, -o DIR */
  if (s[1]) {
    g_bundle.p = p;
    g_bundle.i = p->i;
    g_bundle.rest = s + 1;
  }
  return o->id;
}

int hs_cli_next(hs_cli_parser *p, const hs_cli_option *opts, const char **arg) {
  *arg = NULL;
  if (g_bundle.p == p && g_bundle.i == p->i && g_bundle.rest)
    return next_short(p, opts, g_bundle.rest, arg);
  g_bundle.p = NULL;
  if (p->i >= p->argc) return HS_CLI_END;
  const char *a = p->argv[p->i++];
  if (p->only_positional || a[0] != '-' || a[1] == '\0') { /* "-" is a word: stdin/stdout */
    *arg = a;
    return HS_CLI_POSITIONAL;
  }
  if (strcmp(a, "--") == 0) {
    p->only_positional = 1;
    return hs_cli_next(p, opts, arg);
  }
  if (a[1] != '-') return next_short(p, opts, a + 1, arg);
  const char *name = a + 2, *eq = strchr(name, '=');
  size_t len = eq ? (size_t)(eq - name) : strlen(name);
  int ambiguous;
  const hs_cli_option *o = find_long(opts, name, len, &ambiguous);
  if (!o) {
    if (ambiguous)
      hs_cli_error(p->cmd, "option '--%.*s' is ambiguous (see hscara %s --help)", (int)len, name,
                   p->cmd);
    else hs_cli_error(p->cmd, "unknown option '%s' (see hscara %s --help)", a, p->cmd);
    return HS_CLI_BAD;
  }
  if (!o->has_arg) {
    if (eq) {
      hs_cli_error(p->cmd, "option --%s takes no value", o->name);
      return HS_CLI_BAD;
    }
    return o->id;
  }
  return take_value(p, o, eq ? eq + 1 : NULL, arg, 0);
}

int hs_cli_scenario_arg(hs_cli_scenario *sc, const char *cmd, int id, int set_id,
                        const char *arg) {
  if (id == set_id) {
    sc->sets[sc->nsets++] = arg; /* sets points into argv: never more entries than argv */
    return 1;
  }
  if (id != HS_CLI_POSITIONAL) return 0;
  if (sc->scenario) {
    hs_cli_error(cmd, "more than one scenario ('%s' and '%s')", sc->scenario, arg);
    return -1;
  }
  sc->scenario = arg;
  return 1;
}

int hs_cli_load(const char *cmd, const hs_cli_scenario *sc, hs_experiment_params *p, char *name,
                size_t name_n) {
  hs_error err = {0};
  const char *arg = sc->scenario;
  if (hs_scenario_resolve(arg, p, name, name_n, &err)) { /* "-": stdin, with its limits */
    hs_cli_error(cmd, "%s", err.msg);
    return HS_EXIT_USAGE;
  }
  for (int i = 0; i < sc->nsets; ++i) {
    if (hs_param_set(p, sc->sets[i], &err)) {
      hs_cli_error(cmd, "%s", err.msg);
      return HS_EXIT_USAGE;
    }
  }
  return HS_EXIT_OK;
}

char *hs_cli_scenario_text(const hs_experiment_params *p) {
  return hs_scenario_to_text(p, NULL);
}

void hs_cli_dir_of(const char *path, char *dir, size_t n) {
  const char *slash = strrchr(path, '/');
  if (!slash) snprintf(dir, n, ".");
  else if (slash == path) snprintf(dir, n, "/");
  else snprintf(dir, n, "%.*s", (int)(slash - path), path);
}

int hs_cli_check_summary_name(const char *cmd, const char *summary_fmt,
                              const char *summary_path, const char *base_name) {
  if (summary_fmt && strcmp(summary_fmt, "json") != 0 && strcmp(summary_fmt, "csv") != 0) {
    hs_cli_error(cmd, "--summary %s: expected json or csv", summary_fmt);
    return -1;
  }
  if (!*summary_path) {
    hs_cli_error(cmd, "--summary-file: empty name");
    return -1;
  }
  if (base_name && (!*base_name || strchr(base_name, '/') || strcmp(base_name, ".") == 0 ||
                    strcmp(base_name, "..") == 0)) {
    hs_cli_error(cmd, "--name '%s': expected a file name without '/'", base_name);
    return -1;
  }
  return 0;
}
