/* The thesis force-control law and the ideal passive hopper (see model.h). */
#include <math.h>
#include <stdio.h>

#include "model.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static int check(const char *name, double value, int rule, char *message, int size) {
    /* rule: 0 finite, 1 > 0, 2 >= 0 (as ForceControllerParameters) */
    if (!isfinite(value)) {
        snprintf(message, size, "ForceControllerParameters.%s must be a finite number, got %.17g", name, value);
        return 0;
    }
    if (rule == 1 && !(value > 0.0)) {
        snprintf(message, size, "ForceControllerParameters.%s must be > 0, got %.17g", name, value);
        return 0;
    }
    if (rule == 2 && !(value >= 0.0)) {
        snprintf(message, size, "ForceControllerParameters.%s must be >= 0, got %.17g", name, value);
        return 0;
    }
    return 1;
}

int parameters_valid(const Parameters *p, char *message, int size) {
    double leg;
    if (!(check("body_mass", p->body_mass, 1, message, size) && check("gravity", p->gravity, 1, message, size)
          && check("spring_stiffness", p->spring_stiffness, 1, message, size)
          && check("spring_rest_length", p->spring_rest_length, 1, message, size)
          && check("actuator_rest_length", p->actuator_rest_length, 2, message, size)
          && check("initial_body_height", p->initial_body_height, 1, message, size)
          && check("initial_motor_angle", p->initial_motor_angle, 0, message, size)
          && check("output_radius", p->output_radius, 1, message, size)
          && check("gear_ratio", p->gear_ratio, 1, message, size)
          && check("reflected_inertia", p->reflected_inertia, 1, message, size)
          && check("motor_torque_limit", p->motor_torque_limit, 2, message, size)
          && check("force_kp", p->force_kp, 2, message, size) && check("force_kd", p->force_kd, 2, message, size)
          && check("retract_kp", p->retract_kp, 2, message, size) && check("retract_kd", p->retract_kd, 2, message, size))) {
        return 0;
    }
    leg = p->spring_rest_length + p->actuator_rest_length + p->output_radius / p->gear_ratio * p->initial_motor_angle;
    if (!(p->initial_body_height > leg)) {
        snprintf(message, size, "NominalHopper.initial_body_height must exceed leg_length %.17g m (the hopper starts in flight), got %.17g",
                 leg, p->initial_body_height);
        return 0;
    }
    return 1;
}

Nominal nominal_from(const Parameters *p) {
    Nominal n;
    double leg = p->spring_rest_length + p->actuator_rest_length + p->output_radius / p->gear_ratio * p->initial_motor_angle;
    double speed;
    n.spring_stiffness = p->spring_stiffness;
    n.fall_time = sqrt(2.0 * (p->initial_body_height - leg) / p->gravity);
    speed = p->gravity * n.fall_time;
    n.natural_frequency = sqrt(p->spring_stiffness / p->body_mass);
    n.static_compression = p->gravity / pow(n.natural_frequency, 2.0);
    n.amplitude = hypot(n.static_compression, speed / n.natural_frequency);
    n.phase = atan2(n.static_compression, speed / n.natural_frequency);
    n.stance_duration = (M_PI + 2.0 * n.phase) / n.natural_frequency;
    n.period = 2.0 * n.fall_time + n.stance_duration;
    return n;
}

/* Seconds since the nominal touchdown inside a stance window, or -1. */
static double stance_time(const Nominal *n, double t) {
    double s = fmod(t, n->period);
    if (s < 0.0) s += n->period; /* Python's % for a negative time */
    s -= n->fall_time;
    return (0.0 < s && s < n->stance_duration) ? s : -1.0;
}

static double desired_force(const Nominal *n, double t) {
    double s = stance_time(n, t), force;
    if (s < 0.0) return 0.0;
    force = n->spring_stiffness * (n->static_compression + n->amplitude * sin(n->natural_frequency * s - n->phase));
    return force > 0.0 ? force : 0.0;
}

static double desired_force_rate(const Nominal *n, double t) {
    double s = stance_time(n, t), w = n->natural_frequency;
    if (s < 0.0) return 0.0;
    return n->spring_stiffness * n->amplitude * w * cos(w * s - n->phase);
}

ControlOutput control_law(const Parameters *p, const Nominal *n, double time, double x, double xdot,
                          double theta, double omega) {
    ControlOutput out;
    double rho = p->output_radius / p->gear_ratio;
    double desired = desired_force(n, time);
    double torque, limit = p->motor_torque_limit;
    if (desired > 0.0 || x > 0.0) {
        double angle_per_force = 1.0 / (rho * p->spring_stiffness);
        double measured = p->spring_stiffness * x;
        double error = angle_per_force * (desired - measured);
        double error_rate = angle_per_force * (desired_force_rate(n, time) - p->spring_stiffness * xdot);
        torque = rho * measured + p->force_kp * error + p->force_kd * error_rate;
        out.mode = 1;
    } else {
        torque = p->retract_kp * (p->initial_motor_angle - theta) - p->retract_kd * omega;
        out.mode = 0;
    }
    out.motor_torque = torque < -limit ? -limit : (torque > limit ? limit : torque);
    out.desired_force = desired;
    return out;
}

/* ---- the variable table, by index ----------------------------------------------------------- */

int model_initialize(Model *model, const double stored[], char *message, int size) {
    Parameters *p = &model->parameters;
    p->body_mass = stored[IX_body_mass]; p->gravity = stored[IX_gravity]; p->spring_stiffness = stored[IX_spring_stiffness];
    p->spring_rest_length = stored[IX_spring_rest_length]; p->actuator_rest_length = stored[IX_actuator_rest_length];
    p->initial_body_height = stored[IX_initial_body_height]; p->initial_motor_angle = stored[IX_initial_motor_angle];
    p->output_radius = stored[IX_output_radius]; p->gear_ratio = stored[IX_gear_ratio];
    p->reflected_inertia = stored[IX_reflected_inertia]; p->motor_torque_limit = stored[IX_motor_torque_limit];
    p->force_kp = stored[IX_force_kp]; p->force_kd = stored[IX_force_kd]; p->retract_kp = stored[IX_retract_kp];
    p->retract_kd = stored[IX_retract_kd];
    if (!parameters_valid(p, message, size)) return 0;
    model->nominal = nominal_from(p);
    return 1;
}

ControlOutput model_outputs(const Model *model, const double stored[], double time) {
    ControlOutput out;
    int i;
    for (i = FIRST_INPUT; i < FIRST_INPUT + NUMBER_OF_INPUTS; i++) {
        if (!isfinite(stored[i])) {
            out.motor_torque = NAN;
            out.desired_force = 0.0;
            out.mode = 0;
            return out;
        }
    }
    return control_law(&model->parameters, &model->nominal, time, stored[IX_spring_deflection],
                       stored[IX_spring_deflection_rate], stored[IX_motor_angle], stored[IX_motor_velocity]);
}

int model_real_output(const ControlOutput *outputs, int index, double *value) {
    if (index == IX_motor_torque) *value = outputs->motor_torque;
    else if (index == IX_desired_force) *value = outputs->desired_force;
    else return 0;
    return 1;
}

int model_integer_output(const ControlOutput *outputs, int index, int *value) {
    if (index != IX_mode) return 0;
    *value = outputs->mode;
    return 1;
}
