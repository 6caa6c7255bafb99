/* The gain schedule's rule (maglev/schedule.py): which cell of operating points a design is made
 * for. The low-passed centre gap and common current select a cell of a grid (cell_gap by
 * cell_current); its design is made at the cell's centre; the schedule stays in a cell while the
 * point is within hysteresis cell widths of the centre. */
#ifndef MGL_SCHEDULE_H
#define MGL_SCHEDULE_H

/** The schedule's settings (ControllerConfig's fields of the same names; i_min, i_max the range the
 *  current is held to). */
typedef struct {
    double cell_gap;      /**< gap per cell [m] */
    double cell_current;  /**< current per cell [A] */
    double hysteresis;    /**< a cell is left this many cell widths from its centre [-] */
    double gaps[2];       /**< gaps the schedule has cells for [m] */
    double i_min, i_max;  /**< currents the schedule has cells for [A] */
    double tau;           /**< time constant of the scheduling variables' low-pass [s] */
} MglSchedule;

/** The cell (gap index, current index) of the operating point (gap [m], current [A]): the gap held
 *  to gaps and the current to [i_min, i_max], then rounded half to even (schedule_cell). */
void mgl_schedule_cell(const MglSchedule *s, double gap, double current, int cell[2]);

/** The operating point (g_op [m], i_op [A]) a cell's design is made at (cell_centre). */
void mgl_schedule_centre(const MglSchedule *s, const int cell[2], double *g_op, double *i_op);

/** 1 while the schedule stays in cell at the low-passed point (gap [m], current [A]), else 0 (a
 *  NaN leaves the cell) (within_cell). */
int mgl_schedule_within(const MglSchedule *s, const int cell[2], double gap, double current);

/** Gain a of the scheduling low-pass, x += a (measured - x), at sample period [s] (schedule_coefficient). */
double mgl_schedule_coefficient(const MglSchedule *s, double period);

#endif
