/* The thesis force-control law and the ideal passive hopper, in C (no FMI here).
 *
 * The same formulas, in the same order of operations, as controller/nominal.py and
 * controller/force.py, so that this FMU and the Python one agree to round-off.
 */
#ifndef HOPPER_MODEL_H
#define HOPPER_MODEL_H

typedef struct {
    double body_mass, gravity, spring_stiffness, spring_rest_length, actuator_rest_length;
    double initial_body_height, initial_motor_angle, output_radius, gear_ratio, reflected_inertia;
    double motor_torque_limit, force_kp, force_kd, retract_kp, retract_kd;
} Parameters;

typedef struct {
    double fall_time, stance_duration, period, natural_frequency, static_compression, amplitude, phase;
    double spring_stiffness;
} Nominal;

typedef struct {
    double motor_torque, desired_force;
    int mode; /* 1 force control, 0 flight retract */
} ControlOutput;

/* Checks the parameters; on failure writes a message naming the parameter and the value into
 * `message` (size `size`) and returns 0. */
int parameters_valid(const Parameters *p, char *message, int size);

/* The nominal hopper of valid parameters. */
Nominal nominal_from(const Parameters *p);

/* The saturated command for the measurements at `time`. */
ControlOutput control_law(const Parameters *p, const Nominal *n, double time, double spring_deflection,
                          double spring_deflection_rate, double motor_angle, double motor_velocity);

#endif
