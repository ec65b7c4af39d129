/* libFuzzer target: the `--set KEY=VALUE` parser (hs_param_set) and the message helpers
 * it uses, on arbitrary bytes (cut at the first NUL, as a command-line argument is).
 *
 * Besides the sanitizers' findings and hangs, it checks for every input:
 *   - a refused assignment has a message, and changes no parameter;
 *   - an accepted one changes at most the key it names, and that key's value printed
 *     (hs_param_format) parses back (hs_param_parse) to the same bytes. */
#include <ctype.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hscara/io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void fail(const char *what, const char *msg) {
  fprintf(stderr, "fuzz_set: %s: %s\n", what, msg);
  abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
  if (size > 4096) return 0; /* longer than any argument a person types */
  char *text = malloc(size + 1);
  if (!text) return 0;
  memcpy(text, data, size);
  text[size] = '\0';
  hs_experiment_params p, before;
  hs_experiment_params_default(&p);
  before = p;
  hs_error err = {0};
  int rc = hs_param_set(&p, text, &err);
  if (rc != HS_OK) {
    if (strlen(err.msg) < 8) fail("refused without a message", err.msg);
    if (memcmp(&p, &before, sizeof p) != 0) fail("a refused --set changed the parameters", text);
    /* the message rewriting the run command applies to model messages */
    hs_param_qualify_message(err.msg, sizeof err.msg);
  } else {
    char key[160];
    size_t klen = strcspn(text, "=");
    while (klen > 0 && isspace((unsigned char)text[klen - 1])) --klen;
    snprintf(key, sizeof key, "%.*s", (int)klen, text);
    const hs_param_info *info = hs_param_find(key);
    if (!info) fail("accepted an assignment to no key", text);
    /* nothing outside the key's field (and a list's count) changed */
    const unsigned char *a = (const unsigned char *)&p, *b = (const unsigned char *)&before;
    for (size_t i = 0; i < sizeof p; ++i) {
      int inside = i >= info->offset && i < info->offset + info->size;
      if (info->type == HS_PARAM_POINTS)
        inside |= i >= info->count_offset && i < info->count_offset + sizeof(int);
      if (!inside && a[i] != b[i]) fail("--set changed another field", text);
    }
    char value[4096];
    hs_param_format(&p, info, value, sizeof value);
    hs_experiment_params q = before;
    if (hs_param_parse(&q, info, value, NULL, &err) != HS_OK)
      fail("the printed value does not parse back", value);
    if (memcmp((const char *)&q + info->offset, (const char *)&p + info->offset, info->size))
      fail("the printed value parses to another value", value);
  }
  free(text);
  return 0;
}
