/* Plausibility of the gap readings, as maglev/sensors.py (GapSensorMonitor): out of range, stuck,
 * jump; isolation and reconstruction by the rigid-body parity gap1 - gap2 + gap3 - gap4 = 0; the
 * measured currents against the coils' rating. The state is a plain struct with no pointers; the
 * events (the warnings the FMU logs) are kept in it, a fixed number of fixed-length messages.
 */
#ifndef MAGLEV_SENSORS_H
#define MAGLEV_SENSORS_H

#include <stddef.h>

#define MGL_SENSOR_MIN 4e-3     /**< range of the gap sensors [m] (paper, section 3.1) */
#define MGL_SENSOR_MAX 10e-3
#define MGL_RANGE_TOL 0.05e-3   /**< tolerance band of the range's ends [m] (maglev/sensors.py RANGE_TOL) */
#define MGL_PARITY_TOL 0.2e-3   /**< parity residual above which the four gaps disagree [m] */
#define MGL_JUMP_TOL 0.2e-3     /**< a one-sample change no rigid motion of one pole gives [m] */
#define MGL_FROZEN_EPS 1e-12    /**< a reading that changed by no more than this did not change [m] */
#define MGL_MOVE_EPS 1e-9       /**< another reading moved when it changed by more than this [m] */
#define MGL_FROZEN_TIME 0.01    /**< [s] for the stuck rule */
#define MGL_RECOVER_TIME 0.1    /**< [s] agreement before re-admission */
#define MGL_PERSIST_TIME 0.05   /**< [s] an unisolated inconsistency before it is reported */
#define MGL_FAULT_NONE 0
#define MGL_FAULT_SEVERAL 5

/** Messages kept between two drains, and their length (a longer one is cut). */
#define MGL_EVENT_MAX 8
#define MGL_EVENT_LEN 352

/** sensors.SensorSettings: the monitor's thresholds (mgl_sensor_settings_default: the constants
 *  above). */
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

/** Set up (parameters as GapSensorMonitor(Ts, lo, hi, i_min=, i_max=)) and reset. 0 ok, else msg. */
int mgl_sensors_init(MglGapSensorMonitor *s, double Ts, double lo, double hi, double i_min,
                     double i_max, char *msg, size_t len);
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
