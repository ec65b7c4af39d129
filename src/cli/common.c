/* Helpers shared by the subcommands: messages, option parsing, scenario loading. */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"

void hs_cli_error(const char *what, const char *fmt, ...) {
  va_list ap;
  va_start(ap, fmt);
  fprintf(stderr, "hscara: %s: ", what);
  vfprintf(stderr, fmt, ap);
  fputc('\n', stderr);
  va_end(ap);
}

static const hs_cli_option help_option = {"help", 'h', 0, 'h'};

static const hs_cli_option *find_long(const hs_cli_option *opts, const char *name, size_t len) {
  if (strncmp(name, "help", len) == 0 && len == 4) return &help_option;
  for (const hs_cli_option *o = opts; o && o->name; ++o)
    if (strlen(o->name) == len && strncmp(o->name, name, len) == 0) return o;
  return NULL;
}

static const hs_cli_option *find_short(const hs_cli_option *opts, char c) {
  if (c == 'h') return &help_option;
  for (const hs_cli_option *o = opts; o && o->name; ++o)
    if (o->short_name == c) return o;
  return NULL;
}

int hs_cli_next(hs_cli_parser *p, const hs_cli_option *opts, const char **arg) {
  *arg = NULL;
  if (p->i >= p->argc) return HS_CLI_END;
  const char *a = p->argv[p->i++];
  if (p->only_positional || a[0] != '-' || a[1] == '\0') {
    *arg = a;
    return HS_CLI_POSITIONAL;
  }
  if (strcmp(a, "--") == 0) {
    p->only_positional = 1;
    return hs_cli_next(p, opts, arg);
  }
  const hs_cli_option *o;
  const char *inline_val = NULL;
  if (a[1] == '-') {
    const char *name = a + 2, *eq = strchr(name, '=');
    size_t len = eq ? (size_t)(eq - name) : strlen(name);
    o = find_long(opts, name, len);
    if (eq) inline_val = eq + 1;
  } else {
    o = a[2] == '\0' ? find_short(opts, a[1]) : NULL;
  }
  if (!o) {
    hs_cli_error(p->cmd, "unknown option '%s' (see hscara %s --help)", a, p->cmd);
    return HS_CLI_BAD;
  }
  if (!o->has_arg) {
    if (inline_val) {
      hs_cli_error(p->cmd, "option --%s takes no value", o->name);
      return HS_CLI_BAD;
    }
    return o->id;
  }
  if (inline_val) {
    *arg = inline_val;
  } else if (p->i < p->argc) {
    *arg = p->argv[p->i++];
  } else {
    hs_cli_error(p->cmd, "option --%s needs a value", o->name);
    return HS_CLI_BAD;
  }
  return o->id;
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
  if (hs_scenario_resolve(sc->scenario, p, name, name_n, &err)) {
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
