/* Status codes, instance states and log categories shared by the model and both FMI shells. */
#ifndef THROW_STATUS_H
#define THROW_STATUS_H

/* Same numeric values as fmi2Status and fmi3Status. */
typedef enum {
    StatusOK = 0,
    StatusWarning = 1,
    StatusDiscard = 2,
    StatusError = 3,
    StatusFatal = 4
} Status;

/* Instance states as bits, so each API function can check an allowed-state mask. */
typedef enum {
    StartAndEnd = 1 << 0,
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    StepComplete = 1 << 3,
    StepFailed = 1 << 4,
    Terminated = 1 << 5,
    ErrorState = 1 << 6
} ModelState;

typedef enum { LOG_EVENTS = 0, LOG_WARNING, LOG_ERROR, LOG_ALL, LOG_N_CATEGORIES } LogCategory;

#endif
