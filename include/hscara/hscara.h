/* hscara: simulation and control of high-speed electro-hydraulic SCARA robots on
 * compliant supports. One header for everything. */
#ifndef HSCARA_H
#define HSCARA_H
#include "hscara/common.h"
#include "hscara/fluid.h"
#include "hscara/valve.h"
#include "hscara/actuator.h"
#include "hscara/column.h"
#include "hscara/arm.h"
#include "hscara/plant.h"
#include "hscara/sim.h"
#include "hscara/sense.h"
#include "hscara/control.h"
#include "hscara/timetable.h"
#include "hscara/traj.h"
#include "hscara/experiment.h"
#endif
