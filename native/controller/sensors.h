/* Plausibility of the gap readings, as maglev/sensors.py (GapSensorMonitor): out of range, stuck,
 * jump; isolation and reconstruction by the rigid-body parity gap1 - gap2 + gap3 - gap4 = 0; the
 * measured currents against the coils' rating. The state is a plain struct with no pointers; the
 * events (the warnings the FMU logs) are kept in it, a fixed number of fixed-length messages.
 */
#ifndef MAGLEV_SENSORS_H
#define MAGLEV_SENSORS_H

#include <stddef.h>

#define MGL_FAULT_NONE 0
#define MGL_FAULT_SEVERAL 5

/** Messages kept between two drains, and their length (a longer one is cut). */
#define MGL_EVENT_MAX 8
#define MGL_EVENT_LEN 352

/** sensors.SensorSettings: the monitor's thresholds (mgl_sensor_settings_default: its defaults,
 *  generated from the Python into settings_defaults.h). */
typedef struct {
    double range_tol, parity_tol, jump_tol, frozen_eps, move_eps;
    double frozen_time, recover_time, persist_time;
} MglSensorSettings;

/** The defaults of sensors.SensorSettings. */
void mgl_sensor_settings_default(MglSensorSettings *s);

typedef struct {
    /* parameters */
    MglSensorSettings settings;
    double Ts, lo, hi, i_min, i_max, parity_tol, jump_tol;
    int n_frozen, n_recover, n_persist;
    int enabled;                 /**< 0: readings passed through unchecked */
    /* state */
    int has_prev;
    double prev[4];              /**< readings of the previous sample */
    int frozen[4];               /**< samples a reading stood still while others moved */
    int excluded;                /**< 1..4 sensor excluded, 0 none */
    char reason[112];            /**< why it was excluded */
    int moved, agree, persist;
    int fault;                   /**< 0, 1..4 or 5 (see maglev/sensors.py) */
    double residual;             /**< gap1 - gap2 + gap3 - gap4 of the last sample [m] */
    int out_gap[4], out_i[4];
    /* events, oldest first */
    int ev_first, ev_count, ev_lost;
    char events[MGL_EVENT_MAX][MGL_EVENT_LEN];
} MglGapSensorMonitor;

/** Set up (parameters as GapSensorMonitor(Ts, lo, hi, i_min=, i_max=, settings=)) and reset. 0 ok,
 *  else msg. */
int mgl_sensors_init(MglGapSensorMonitor *s, double Ts, double lo, double hi, double i_min,
                     double i_max, const MglSensorSettings *settings, char *msg, size_t len);
/** Other settings (GapSensorMonitor(settings=)): parity_tol and jump_tol from them, the rules'
 *  counts for the present Ts; the history is kept. */
void mgl_sensors_configure(MglGapSensorMonitor *s, const MglSensorSettings *settings);
/** Count the rules' times in samples of Ts [s] from now on (GapSensorMonitor.set_period). */
void mgl_sensors_set_period(MglGapSensorMonitor *s, double Ts);
/** Forget the history: all sensors valid, no fault (the events are kept). */
void mgl_sensors_reset(MglGapSensorMonitor *s);
/** One sample: the gaps the controller should use [m]. */
void mgl_sensors_check(MglGapSensorMonitor *s, const double gaps[4], const double currents[4],
                       double used[4]);
/** The oldest event not yet drained: 1 and its message, or 0. */
int mgl_sensors_next_event(MglGapSensorMonitor *s, char *msg, size_t len);

#endif
