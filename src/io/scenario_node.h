/* A scenario value from the YAML tree, for other readers of the tree (study files'
 * `set:`). Private to the library. */
#ifndef HSCARA_IO_SCENARIO_NODE_H
#define HSCARA_IO_SCENARIO_NODE_H

#include "hscara/io.h"
#include "yamltree.h"

/* Applies the value val of the registry key info to p as a scenario file does: a scalar
 * parsed by the registry, a pair or a list of points node by node; key is the key's node
 * (messages name NAME:LINE:COL of it and the key). */
int hs_scenario_apply_node(const hs_yt_tree *t, const char *name, const hs_param_info *info,
                           const hs_yt_node *key, const hs_yt_node *val, hs_experiment_params *p,
                           hs_error *err);

#endif
