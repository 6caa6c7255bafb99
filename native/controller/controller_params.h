/* The native controller's settings: the controller FMU's parameters, the design's tunables and the
 * estimators' settings (maglev.config.ControllerConfig's fields, same names and units). Read by the
 * supervisor (supervisor.h) and the facade (maglev_controller.h). */
#ifndef MGL_CONTROLLER_PARAMS_H
#define MGL_CONTROLLER_PARAMS_H

#include "coil.h"
#include "delay.h"
#include "design.h"
#include "maglev_params.h"
#include "sensors.h"
#include "timing.h"

/** The controller FMU's parameters (the pythonfmu MaglevController's, same names and units). */
typedef struct {
    double Ts;              /**< sample period [s] */
    double tau;             /**< Kessler equivalent time constant [s] */
    double fc;              /**< cut-off of the semi-zero-power low-pass filter [Hz] */
    double e_max;           /**< amplifier voltage limit per coil [V] */
    int delay_steps;        /**< computational delay the design assumes: 0, 1 or -1 (auto) */
    int observer;           /**< 1 disturbance observer (eq. 22), 0 Luenberger (eq. 12) */
    int integral;           /**< 1 gap-length control with integral (eq. 18), 0 eq. (17) only */
    int adapt_coil;         /**< 1 identify the coils' L and R and design for them (coil.h), 0 not */
    double z_min, z_max;    /**< range of the gap command [m] */
    double i_min, i_max;    /**< coil current limits [A] */
    double gap_sensor_min, gap_sensor_max;  /**< range of the gap sensors [m] */
    MglPlantParams nominal; /**< nominal plant the design uses */
    /* the design's tunables (ControllerConfig's fields of the same names; the FMU's parameters
     * among them are maglev.config.TUNING_PARAMETERS) */
    double observer_speeds[MGL_N_OBSERVER_SPEEDS]; /**< observer poles as multiples of the
                                                        Kessler poles' magnitude [-] */
    double cell_gap, cell_current;  /**< the gain schedule's cell: gap [m], current [A] */
    double hysteresis;      /**< a cell is left this many cell widths from its centre [-] */
    double schedule_gaps[2];  /**< gaps the schedule has cells for [m] */
    double schedule_tau;    /**< time constant of the scheduling variables' low-pass [s] */
    double current_limit_tau;  /**< time constant of the current limiter's approach [s] */
    /* the estimators' settings (ControllerConfig.timing, .sensors, .coil) */
    MglTimingSettings timing;
    MglSensorSettings sensors;
    MglCoilSettings coil;
} MglControllerParams;

#endif
