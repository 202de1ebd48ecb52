/*
 * What python_loader.c gives the API files (python_loader_fmi2.c, python_loader_fmi3.c): the
 * model's name and the bring-up of CPython and pythonfmu's library. The loader names no model
 * at compile time (one binary serves every FMU of a version): it is named by its own file,
 * binaries/<platform>/<model>.so, as the standard names an FMU's binary.
 */
#ifndef HOPPER_PYTHON_LOADER_H
#define HOPPER_PYTHON_LOADER_H

#include <stddef.h>

#define TEXT 4096

/* The model identifier: this library's file name without its extension ("HopperPlant3"). */
__attribute__((visibility("hidden"))) const char *loader_model(void);

/* Takes the FMI functions of pythonfmu's library (its dlopen handle); 0, or -1 with the reason. */
typedef int (*Resolver)(void *library, char *why, size_t size);

/* Once per process (the first successful call does the work, under a lock): CPython in the
 * process, pythonfmu's library loaded and 'resolve' given it. 1 when ready, else 0 with the
 * reason in 'why'; fallbacks it took, for a warning, in 'notes' (empty when none). Hidden: the
 * FMU's library exports the FMI functions only. */
__attribute__((visibility("hidden"))) int loader_ready(const char *resource_location, Resolver resolve, char *why, size_t size,
                                                       char *notes, size_t notes_size);

/* After each successful instantiation by pythonfmu's library: the first one arranges that its
 * interpreter state is released at exit before the C++ runtime destroys it (python_loader.c). */
__attribute__((visibility("hidden"))) void loader_instantiated(void);

#endif
