/* Finiteness by the bit pattern of an IEEE 754 binary64: the one test every finiteness check of
   the FMU uses (the maths, the model's checks, the generated setters through var_check_set, the
   shells). isfinite() and isnan() do not survive -ffinite-math-only (part of -ffast-math and
   -Ofast): the compiler may assume that no value is NaN or infinite and fold them to constants,
   so a NaN input would be taken and come out in the torques. An integer test of the exponent
   bits (all ones: infinite or NaN) is not a floating-point operation and stays, whatever the
   floating-point flags. Header only, so the flat sources/ of the FMU carry it as it is. */
#ifndef THROW_FINITE_H
#define THROW_FINITE_H

#include <stdint.h>
#include <string.h>

#define FINITE_EXPONENT_MASK UINT64_C(0x7ff0000000000000)
#define FINITE_MAGNITUDE_MASK UINT64_C(0x7fffffffffffffff)

/* The 64 bits of x (memcpy: the defined way to read them, compiled to one move). */
static inline uint64_t num_bits(double x) {
    uint64_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

/* 1 if x is neither infinite nor NaN. */
static inline int num_is_finite(double x) {
    return (num_bits(x) & FINITE_EXPONENT_MASK) != FINITE_EXPONENT_MASK;
}

/* 1 if x is a NaN (exponent all ones, fraction not zero), of either sign. */
static inline int num_is_nan(double x) {
    return (num_bits(x) & FINITE_MAGNITUDE_MASK) > FINITE_EXPONENT_MASK;
}

#endif
