/* Parameter registry: lookup, nearest-key suggestion, parsing and formatting of values.
 * The table itself is in param_table.c. */
#include <ctype.h>
#include <errno.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"
#include "../study/internal.h"

int hs_param_is_belief(const hs_param_info *info) {
  return strncmp(info->key, "control.model.", 14) == 0;
}

int hs_param_is_unset(const hs_experiment_params *p, const hs_param_info *info) {
  if (info->type != HS_PARAM_DOUBLE || !hs_param_is_belief(info)) return 0;
  double v;
  memcpy(&v, (const char *)p + info->offset, sizeof v);
  return isnan(v);
}

const hs_param_info *hs_param_find(const char *key) {
  const int n = hs_param_count();
  for (int i = 0; i < n; ++i)
    if (strcmp(hs_param_at(i)->key, key) == 0) return hs_param_at(i);
  return NULL;
}

static int count_components(const char *s) {
  int n = 1;
  for (; *s; ++s) n += *s == '.';
  return n;
}

/* Levenshtein distance, two rows; keys are short (< 80 characters). Once every entry of
 * a row exceeds cap the distance does too: cap + 1 is returned at once, so the search for
 * the nearest key costs little more than the distance to the best candidate. */
static int edit_distance(const char *a, size_t na, const char *b, size_t nb, int cap) {
  enum { MAXLEN = 128 };
  if (na >= MAXLEN) na = MAXLEN - 1;
  if (nb >= MAXLEN) nb = MAXLEN - 1;
  int prev[MAXLEN], cur[MAXLEN];
  for (size_t j = 0; j <= nb; ++j) prev[j] = (int)j;
  for (size_t i = 1; i <= na; ++i) {
    cur[0] = (int)i;
    int row_min = cur[0];
    for (size_t j = 1; j <= nb; ++j) {
      int sub = prev[j - 1] + (a[i - 1] != b[j - 1]);
      int del = prev[j] + 1, ins = cur[j - 1] + 1;
      int best = sub < del ? sub : del;
      cur[j] = best < ins ? best : ins;
      if (cur[j] < row_min) row_min = cur[j];
    }
    if (row_min > cap) return cap + 1;
    memcpy(prev, cur, sizeof(int) * (nb + 1));
  }
  return prev[nb];
}

const char *hs_param_nearest(const char *key) {
  static char best[128];
  const int depth = count_components(key);
  const size_t nk = strlen(key);
  /* a key more than a third of its length away is no suggestion, only noise */
  int limit = (int)(nk < 300 ? nk : 300) / 3 + 1, best_score = -1;
  for (int i = 0; i < hs_param_count(); ++i) {
    const char *cand = hs_param_at(i)->key;
    /* the candidate cut to as many components as key: a group name for a group */
    size_t len = 0;
    for (int c = 0; cand[len]; ++len)
      if (cand[len] == '.' && ++c == depth) break;
    /* a missing unit suffix is the commonest slip: a key that extends key wins */
    int score;
    if (len > nk && strncmp(cand, key, nk) == 0) score = 1;
    /* the lengths' difference bounds the distance from below */
    else if ((len > nk ? len - nk : nk - len) > (size_t)limit) continue;
    else score = edit_distance(key, nk, cand, len, limit);
    if (score <= limit && (best_score < 0 || score < best_score)) {
      best_score = score;
      limit = score;
      snprintf(best, sizeof best, "%.*s", (int)len, cand);
    }
  }
  return best_score < 0 ? NULL : best;
}

/* Shortest "%.Ng" that reads back to exactly v, so that printed scenarios are both
 * readable and exact (the round trip params -> file -> params is the identity). */
static int format_double(double v, char *buf, size_t n) {
  char tmp[40];
  for (int prec = 6; prec <= 17; ++prec) {
    snprintf(tmp, sizeof tmp, "%.*g", prec, v);
    if (strtod(tmp, NULL) == v) break;
  }
  return snprintf(buf, n, "%s", tmp);
}

void hs_param_range_text(const hs_param_info *info, char *buf, size_t n) {
  if (info->type == HS_PARAM_STRING) {
    snprintf(buf, n, "file name, \"\" = none");
    return;
  }
  if (info->type == HS_PARAM_BOOL) {
    snprintf(buf, n, "false | true");
    return;
  }
  if (info->type == HS_PARAM_ENUM) {
    size_t used = 0;
    buf[0] = '\0';
    for (const hs_param_enum *e = info->names; e->name && used < n; ++e) {
      int w = snprintf(buf + used, n - used, "%s%s", e == info->names ? "" : " | ", e->name);
      if (w < 0) break;
      used += (size_t)w;
    }
    return;
  }
  /* the bounds exactly (shortest text that reads back to the same double): a rounded
   * bound would reject its own printed value (6.28319 outside "[-6.28319, 6.28319]") */
  char lo[40], hi[40];
  format_double(info->min, lo, sizeof lo);
  format_double(info->max, hi, sizeof hi);
  snprintf(buf, n, "%c%s, %s%c", (info->flags & HS_PARAM_MIN_OPEN) ? '(' : '[', lo, hi,
           (info->flags & HS_PARAM_MAX_OPEN) ? ')' : ']');
}

static bool in_range(const hs_param_info *info, double v) {
  if (info->flags & HS_PARAM_MIN_OPEN ? !(v > info->min) : !(v >= info->min)) return false;
  if (info->flags & HS_PARAM_MAX_OPEN ? !(v < info->max) : !(v <= info->max)) return false;
  return true;
}

static const char *skip_space(const char *s) {
  while (isspace((unsigned char)*s)) ++s;
  return s;
}

/* Why a text is not a usable number; NULL when it is one. */
typedef enum num_status { NUM_OK = 0, NUM_NOT, NUM_NONFINITE, NUM_TOO_LARGE, NUM_TOO_SMALL } num_status;

static const char *num_reason(num_status st) {
  switch (st) {
  case NUM_OK: return NULL;
  case NUM_NOT: return "not a number";
  case NUM_NONFINITE: return "not a finite number";
  case NUM_TOO_LARGE: return "too large: beyond the largest double, 1.7976931348623157e+308";
  case NUM_TOO_SMALL:
    return "too small: nonzero but below the smallest normal double, 2.2250738585072014e-308 "
           "(write 0 for zero)";
  }
  return "not a number";
}

/* The number that is all of [s, end): blanks around it allowed, nothing else. Parsed in
 * place (no copy, so no length limit): strtod stops at the ',' or ']' that end an element
 * and at the NUL that ends the text, so it never reads past end. glibc's strtod sets
 * ERANGE on overflow and on underflow to zero or to a subnormal: both are refused with
 * their own reason, as a silently flushed or imprecise value would be a surprise. */
static num_status parse_number(const char *s, const char *end, double *out) {
  s = skip_space(s);
  if (s >= end) return NUM_NOT;
  char *e;
  errno = 0;
  double v = strtod(s, &e);
  const int range_error = errno == ERANGE;
  if (e == s || e > end) return NUM_NOT;
  const char *rest = e;
  while (rest < end && isspace((unsigned char)*rest)) ++rest;
  if (rest != end) return NUM_NOT;
  if (isnan(v)) return NUM_NONFINITE;
  if (isinf(v)) return range_error ? NUM_TOO_LARGE : NUM_NONFINITE;
  if (range_error || (v != 0 && fabs(v) < DBL_MIN)) return NUM_TOO_SMALL;
  *out = v;
  return NUM_OK;
}

/* One pair "[a, b]" (or "a, b" when it is the whole text) starting at s; *end: in, the
 * end of the text; out, just past the pair. */
static bool parse_pair(const char *s, const char **end, double v[2], num_status *why) {
  s = skip_space(s);
  const char *stop;
  if (*s == '[') {
    stop = memchr(s, ']', (size_t)(*end - s));
    if (!stop) return false;
    ++s;
  } else {
    stop = *end;
  }
  const char *comma = memchr(s, ',', (size_t)(stop - s));
  if (!comma) return false;
  num_status a = parse_number(s, comma, &v[0]), b = parse_number(comma + 1, stop, &v[1]);
  if (a || b) {
    *why = a ? a : b;
    return false;
  }
  *end = *stop == ']' ? stop + 1 : stop;
  return true;
}

static int value_error(hs_error *err, const hs_param_info *info, const char *text,
                       const char *where, const char *what) {
  char range[160];
  hs_param_range_text(info, range, sizeof range);
  const bool has_unit = info->unit && strcmp(info->unit, "-") != 0;
  return hs_error_set(err, HS_EINVAL, "%s%s%s = '%s': %s; expected %s%s%s%s", where ? where : "",
                      where ? ": " : "", info->key, text, what,
                      info->type == HS_PARAM_VEC2     ? "[a, b], each in "
                      : info->type == HS_PARAM_POINTS ? "[[x, y], ...], each in "
                                                      : "", range,
                      has_unit ? " " : "", has_unit ? info->unit : "");
}

static void *field(hs_experiment_params *p, const hs_param_info *info) {
  return (char *)p + info->offset;
}
static const void *cfield(const hs_experiment_params *p, const hs_param_info *info) {
  return (const char *)p + info->offset;
}

static void store_int(void *dst, size_t size, int v) {
  if (size == sizeof(int)) {
    memcpy(dst, &v, sizeof v);
  } else {
    unsigned char b = (unsigned char)(v != 0); /* bool */
    memcpy(dst, &b, 1);
  }
}
static int load_int(const void *src, size_t size) {
  if (size == sizeof(int)) {
    int v;
    memcpy(&v, src, sizeof v);
    return v;
  }
  unsigned char b;
  memcpy(&b, src, 1);
  return b;
}

/* Why text cannot be a STRING value (NULL if it can): it must be printable and valid
 * UTF-8, as a scenario file must be (a printed scenario reads back), and is never a
 * control character, a UTF-16 surrogate, U+FEFF or a noncharacter U+FFFE/U+FFFF. */
static const char *text_problem(const char *text) {
  const unsigned char *s = (const unsigned char *)text;
  while (*s) {
    unsigned c = *s, cp, need;
    if (c >= 0x20 && c < 0x7F) {
      ++s;
      continue;
    }
    if (c < 0x80) return "a control character";
    if (c >= 0xC2 && c <= 0xDF) need = 1, cp = c & 0x1Fu;
    else if (c >= 0xE0 && c <= 0xEF) need = 2, cp = c & 0x0Fu;
    else if (c >= 0xF0 && c <= 0xF4) need = 3, cp = c & 0x07u;
    else return "not valid UTF-8";
    for (unsigned k = 1; k <= need; ++k) {
      if ((s[k] & 0xC0u) != 0x80u) return "not valid UTF-8";
      cp = (cp << 6) | (s[k] & 0x3Fu);
    }
    /* overlong forms, beyond U+10FFFF, surrogates, C1 controls, BOM, noncharacters */
    if ((need == 2 && cp < 0x800) || (need == 3 && (cp < 0x10000 || cp > 0x10FFFF)) ||
        (cp >= 0xD800 && cp <= 0xDFFF) || cp < 0xA0 || cp == 0xFEFF || cp == 0xFFFE ||
        cp == 0xFFFF)
      return "not a printable character";
    s += need + 1;
  }
  return NULL;
}

/* Most pairs a POINTS key holds (the registry test checks every table entry fits). */
#define POINTS_MAX 64

static int store_pairs(hs_experiment_params *p, const hs_param_info *info, const double (*v)[2],
                       int count) {
  if (info->type == HS_PARAM_VEC2) {
    memcpy(field(p, info), v[0], 2 * sizeof(double));
  } else {
    memset(field(p, info), 0, info->size);
    memcpy(field(p, info), v, sizeof(double) * 2 * (size_t)count);
    memcpy((char *)p + info->count_offset, &count, sizeof count);
  }
  return HS_OK;
}

int hs_param_points_capacity(const hs_param_info *info) {
  if (info->type == HS_PARAM_VEC2) return 1;
  if (info->type != HS_PARAM_POINTS) return 0;
  int cap = (int)(info->size / (2 * sizeof(double)));
  return cap < POINTS_MAX ? cap : POINTS_MAX;
}

int hs_param_parse(hs_experiment_params *p, const hs_param_info *info, const char *text,
                   const char *where, hs_error *err) {
  const char *end = text + strlen(text);
  num_status why = NUM_NOT;
  switch (info->type) {
  case HS_PARAM_DOUBLE: {
    double v;
    if ((why = parse_number(text, end, &v)) != NUM_OK)
      return value_error(err, info, text, where, num_reason(why));
    if (!in_range(info, v)) return value_error(err, info, text, where, "out of range");
    memcpy(field(p, info), &v, sizeof v);
    return HS_OK;
  }
  case HS_PARAM_INT: {
    double v;
    if ((why = parse_number(text, end, &v)) != NUM_OK)
      return value_error(err, info, text, where, num_reason(why));
    /* every int is exact in a double; the bounds are INT_MIN..INT_MAX themselves */
    if (v != floor(v) || v < (double)INT_MIN || v > (double)INT_MAX)
      return value_error(err, info, text, where, "not an integer");
    if (!in_range(info, v)) return value_error(err, info, text, where, "out of range");
    store_int(field(p, info), info->size, (int)v);
    return HS_OK;
  }
  case HS_PARAM_BOOL: {
    static const char *const yes[] = {"true", "yes", "on", "1"};
    static const char *const no[] = {"false", "no", "off", "0"};
    const char *s = skip_space(text);
    for (size_t i = 0; i < 4; ++i) {
      if (strcmp(s, yes[i]) == 0) {
        store_int(field(p, info), info->size, 1);
        return HS_OK;
      }
      if (strcmp(s, no[i]) == 0) {
        store_int(field(p, info), info->size, 0);
        return HS_OK;
      }
    }
    return value_error(err, info, text, where, "not a boolean");
  }
  case HS_PARAM_ENUM: {
    const char *s = skip_space(text);
    for (const hs_param_enum *e = info->names; e->name; ++e)
      if (strcmp(s, e->name) == 0) {
        store_int(field(p, info), info->size, e->value);
        return HS_OK;
      }
    return value_error(err, info, text, where, "not one of the names");
  }
  case HS_PARAM_VEC2: {
    double v[1][2];
    const char *e = end;
    if (!parse_pair(text, &e, v[0], &why) || *skip_space(e))
      return value_error(err, info, text, where,
                         why == NUM_NOT ? "not a pair of numbers" : num_reason(why));
    if (!in_range(info, v[0][0]) || !in_range(info, v[0][1]))
      return value_error(err, info, text, where, "out of range");
    return store_pairs(p, info, (const double (*)[2])v, 1);
  }
  case HS_PARAM_STRING: {
    const char *bad = text_problem(text);
    if (bad) return value_error(err, info, text, where, bad);
    if (strlen(text) >= info->size) return value_error(err, info, text, where, "too long");
    memset(field(p, info), 0, info->size);
    memcpy(field(p, info), text, strlen(text));
    return HS_OK;
  }
  case HS_PARAM_POINTS: {
    /* "[[x, y], [x, y], ...]" */
    const int cap = hs_param_points_capacity(info);
    const char *s = skip_space(text);
    if (*s != '[') return value_error(err, info, text, where, "not a list of pairs");
    s = skip_space(s + 1);
    double pts[POINTS_MAX][2];
    int count = 0;
    while (*s != ']') {
      if (count >= cap) return value_error(err, info, text, where, "too many points");
      const char *e = end;
      if (!parse_pair(s, &e, pts[count], &why))
        return value_error(err, info, text, where,
                           why == NUM_NOT ? "not a list of pairs" : num_reason(why));
      if (!in_range(info, pts[count][0]) || !in_range(info, pts[count][1]))
        return value_error(err, info, text, where, "out of range");
      ++count;
      s = skip_space(e);
      if (*s == ',') s = skip_space(s + 1);
      else if (*s != ']') return value_error(err, info, text, where, "not a list of pairs");
    }
    if (*skip_space(s + 1)) return value_error(err, info, text, where, "not a list of pairs");
    if (count < info->min_count) return value_error(err, info, text, where, "too few points");
    return store_pairs(p, info, (const double (*)[2])pts, count);
  }
  }
  return hs_error_set(err, HS_EINVAL, "%s: unknown parameter type", info->key);
}

int hs_param_parse_element(const hs_param_info *info, const char *text, const char *elem,
                           const char *where, double *v, hs_error *err) {
  num_status why = parse_number(text, text + strlen(text), v);
  const char *what = why ? num_reason(why) : !in_range(info, *v) ? "out of range" : NULL;
  if (!what) return HS_OK;
  char range[160];
  hs_param_range_text(info, range, sizeof range);
  const bool has_unit = info->unit && strcmp(info->unit, "-") != 0;
  return hs_error_set(err, HS_EINVAL, "%s%s%s%s = '%s': %s; expected %s%s%s%s",
                      where ? where : "", where ? ": " : "", info->key, elem, text, what,
                      info->type == HS_PARAM_VEC2 ? "[a, b], each in " : "[[x, y], ...], each in ",
                      range, has_unit ? " " : "", has_unit ? info->unit : "");
}

int hs_param_store_pairs(hs_experiment_params *p, const hs_param_info *info,
                         const double (*v)[2], int count, const char *where, hs_error *err) {
  const int cap = hs_param_points_capacity(info);
  const char *w = where ? where : "", *sep = where ? ": " : "";
  if (info->type == HS_PARAM_VEC2 && count != 1)
    return hs_error_set(err, HS_EINVAL, "%s%s%s: expected one pair [a, b]", w, sep, info->key);
  if (info->type == HS_PARAM_POINTS && (count < info->min_count || count > cap))
    return hs_error_set(err, HS_EINVAL, "%s%s%s: %d points; expected %d to %d pairs [x, y]", w,
                        sep, info->key, count, info->min_count, cap);
  if (cap == 0) return hs_error_set(err, HS_EINVAL, "%s%s%s: not a list key", w, sep, info->key);
  for (int i = 0; i < count; ++i)
    if (!in_range(info, v[i][0]) || !in_range(info, v[i][1]))
      return hs_error_set(err, HS_EINVAL, "%s%s%s: point %d out of range", w, sep, info->key, i);
  return store_pairs(p, info, v, count);
}

int hs_param_format(const hs_experiment_params *p, const hs_param_info *info, char *buf,
                    size_t n) {
  const void *src = cfield(p, info);
  switch (info->type) {
  case HS_PARAM_DOUBLE: {
    double v;
    memcpy(&v, src, sizeof v);
    return format_double(v, buf, n);
  }
  case HS_PARAM_INT: return snprintf(buf, n, "%d", load_int(src, info->size));
  case HS_PARAM_STRING: {
    const char *z = memchr(src, '\0', info->size);
    return snprintf(buf, n, "%.*s", (int)(z ? z - (const char *)src : (long)info->size),
                    (const char *)src);
  }
  case HS_PARAM_BOOL: return snprintf(buf, n, "%s", load_int(src, info->size) ? "true" : "false");
  case HS_PARAM_ENUM: {
    int v = load_int(src, info->size);
    for (const hs_param_enum *e = info->names; e->name; ++e)
      if (e->value == v) return snprintf(buf, n, "%s", e->name);
    return snprintf(buf, n, "%d", v); /* not a valid name: the reader will say so */
  }
  case HS_PARAM_VEC2: {
    double v[2];
    memcpy(v, src, sizeof v);
    char a[40], b[40];
    format_double(v[0], a, sizeof a);
    format_double(v[1], b, sizeof b);
    return snprintf(buf, n, "[%s, %s]", a, b);
  }
  case HS_PARAM_POINTS: {
    int count;
    memcpy(&count, (const char *)p + info->count_offset, sizeof count);
    const int cap = (int)(info->size / (2 * sizeof(double)));
    if (count < 0) count = 0;
    if (count > cap) count = cap;
    /* appended piecewise; used stays the length the full text would have */
    size_t used = 0;
    for (int i = 0; i <= count; ++i) {
      char item[96];
      if (i == count) {
        snprintf(item, sizeof item, "%s]", count ? "" : "[");
      } else {
        double v[2];
        memcpy(v, (const double *)src + 2 * i, sizeof v);
        char a[40], b[40];
        format_double(v[0], a, sizeof a);
        format_double(v[1], b, sizeof b);
        snprintf(item, sizeof item, "%s[%s, %s]", i ? ", " : "[", a, b);
      }
      size_t len = strlen(item);
      if (used + len < n) memcpy(buf + used, item, len + 1);
      else if (used < n) buf[used] = '\0';
      used += len;
    }
    return (int)used;
  }
  }
  return snprintf(buf, n, "?");
}

int hs_param_group_children(const char *group, char *buf, size_t n) {
  const size_t gl = strlen(group);
  size_t used = 0;
  int count = 0;
  const char *prev = NULL;
  size_t prev_len = 0;
  if (n) buf[0] = '\0';
  /* groups are contiguous in the table, so equal children are adjacent */
  for (int i = 0; i < hs_param_count(); ++i) {
    const char *k = hs_param_at(i)->key;
    if (strncmp(k, group, gl) != 0 || k[gl] != '.') continue;
    const char *child = k + gl + 1, *dot = strchr(child, '.');
    size_t len = dot ? (size_t)(dot - child) : strlen(child);
    if (prev && prev_len == len && strncmp(prev, child, len) == 0) continue;
    prev = child;
    prev_len = len;
    ++count;
    if (used < n) {
      int w = snprintf(buf + used, n - used, "%s%.*s%s", count > 1 ? ", " : "", (int)len, child,
                       dot ? ".*" : "");
      if (w > 0) used += (size_t)w;
    }
  }
  return count;
}

int hs_param_section_error(hs_error *err, const char *where, const char *group) {
  char keys[HS_ERRMSG_LEN];
  hs_param_group_children(group, keys, sizeof keys);
  return hs_error_set(err, HS_EINVAL, "%s%s'%s' is a section, not a key; its keys: %s",
                      where ? where : "", where ? ": " : "", group, keys);
}

const hs_param_migration *hs_param_migration_find(const hs_param_migration *table,
                                                  const char *key) {
  for (const hs_param_migration *m = table; m && m->old_key; ++m)
    if (strcmp(m->old_key, key) == 0) return m;
  return NULL;
}

int hs_param_migration_error(hs_error *err, const char *where, const hs_param_migration *m) {
  const char *w = where ? where : "", *sep = where ? ": " : "";
  if (m->new_key)
    return hs_error_set(err, HS_EINVAL, "%s%s'%s' was renamed to '%s' in scenario format %d%s%s",
                        w, sep, m->old_key, m->new_key, m->format, m->note ? ": " : "",
                        m->note ? m->note : "");
  return hs_error_set(err, HS_EINVAL, "%s%s'%s' was removed in scenario format %d%s%s", w, sep,
                      m->old_key, m->format, m->note ? ": " : "", m->note ? m->note : "");
}

int hs_param_set(hs_experiment_params *p, const char *assignment, hs_error *err) {
  return hs_param_set_where(p, assignment, "--set", err);
}

int hs_param_set_where(hs_experiment_params *p, const char *assignment, const char *where,
                       hs_error *err) {
  const char *w = where ? where : "", *sep = where ? ": " : "";
  const char *eq = strchr(assignment, '=');
  if (!eq || eq == assignment)
    return hs_error_set(err, HS_EINVAL, "%s%s'%s': expected key=value", w, sep, assignment);
  char key[128];
  size_t klen = (size_t)(eq - assignment);
  while (klen > 0 && isspace((unsigned char)assignment[klen - 1])) --klen;
  if (klen >= sizeof key)
    return hs_error_set(err, HS_EINVAL, "%s%s'%.40s...': key too long", w, sep, assignment);
  memcpy(key, assignment, klen);
  key[klen] = '\0';
  const hs_param_info *info = hs_param_find(key);
  if (!info) {
    if (hs_param_group_children(key, NULL, 0) > 0)
      return hs_param_section_error(err, where, key);
    /* a command line is today's: an old name fails, naming the new one */
    const hs_param_migration *m = hs_param_migration_find(hs_param_migrations(), key);
    if (m) return hs_param_migration_error(err, where, m);
    /* a study's derived key (both actuators, both valves): a study case reruns as is */
    int rc = hs_derived_key_set(p, key, eq + 1, where, err);
    if (rc != 1) return rc;
    const char *near = hs_param_nearest(key);
    return hs_error_set(err, HS_EINVAL, "%s%sunknown key '%s'%s%s%s", w, sep, key,
                        near ? " (did you mean '" : "", near ? near : "", near ? "'?)" : "");
  }
  return hs_param_parse(p, info, eq + 1, where, err);
}

void hs_param_qualify_message(char *msg, size_t n) {
  size_t len = strcspn(msg, " :=[");
  if (len == 0 || len >= 120) return;
  char key[128];
  memcpy(key, msg, len);
  key[len] = '\0';
  if (hs_param_find(key)) return;
  /* the registry key that ends in "." key ("valve1.x" -> "plant.valve1.x"), else one that
   * is key plus a unit suffix ("traj.line.start" -> "traj.line.start_m") */
  const char *repl = NULL;
  for (int i = 0; i < hs_param_count() && !repl; ++i) {
    const char *k = hs_param_at(i)->key;
    size_t kl = strlen(k);
    if (kl > len && k[kl - len - 1] == '.' && strcmp(k + kl - len, key) == 0) repl = k;
  }
  for (int i = 0; i < hs_param_count() && !repl; ++i) {
    const char *k = hs_param_at(i)->key;
    if (strncmp(k, key, len) == 0 && k[len] == '_' && !strchr(k + len, '.')) repl = k;
  }
  if (!repl) return;
  size_t rl = strlen(repl), total = strlen(msg);
  if (total - len + rl + 1 > n) return;
  memmove(msg + rl, msg + len, total - len + 1);
  memcpy(msg, repl, rl);
}
