/* The check of an FMU state before the instance takes it (fmi/instance.c). */
#ifndef THROW_MODEL_STATE_H
#define THROW_MODEL_STATE_H

#include <stddef.h>

#include "config.h"

/* Where a deserialized or set FMU state contradicts itself or the parameter ranges: 0 if it is
   consistent; else 1 and a sentence naming the field into msg. */
int model_state_problem(const ModelData *d, char *msg, size_t len);

#endif
