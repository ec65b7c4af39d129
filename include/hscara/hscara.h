/* hscara: simulation and control of high-speed electro-hydraulic SCARA robots on
 * compliant supports. One header for everything: every public header is included here
 * (a test checks this), and each of them compiles as C11 and as C++ (extern "C").
 * Ownership and error conventions of the API: docs/api.md. */
#ifndef HSCARA_H
#define HSCARA_H
#include "hscara/version.h"
#include "hscara/common.h"
#include "hscara/fluid.h"
#include "hscara/valve.h"
#include "hscara/actuator.h"
#include "hscara/column.h"
#include "hscara/arm.h"
#include "hscara/supply.h"
#include "hscara/plant.h"
#include "hscara/analysis.h"
#include "hscara/sim.h"
#include "hscara/sense.h"
#include "hscara/motion.h"
#include "hscara/dob.h"
#include "hscara/control.h"
#include "hscara/damping.h"
#include "hscara/shaper.h"
#include "hscara/timetable.h"
#include "hscara/plan.h"
#include "hscara/traj.h"
#include "hscara/loop.h"
#include "hscara/experiment.h"
#include "hscara/metrics.h"
#include "hscara/linearize.h"
#include "hscara/handles.h"
#include "hscara/io.h"
#include "hscara/plot.h"
#include "hscara/reproduce.h"
#include "hscara/study.h"
#include "hscara/sweep.h"
#include "hscara/results.h"
#include "hscara/rt_shm.h"
#endif
