/* The logger callback given to every FMU instance (fmi2CallbackLogger).
 *
 * FMI 2.0 makes the logger a C variadic function (printf-style message and
 * arguments), which stable Rust cannot define; this file formats the message
 * and hands the text to harness_fmu_message in fmu.rs, together with the
 * componentEnvironment the harness gave that instance. The environment is
 * how a message finds its instance: names need not be unique (the diagnosis
 * runs copies of one scenario on several threads with the same names). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

/* The fmi2 types this file needs (fmi2TypesPlatform.h, fmi2FunctionTypes.h). */
typedef void *fmi2ComponentEnvironment;
typedef const char *fmi2String;
typedef int fmi2Status; /* an enum in the standard's header: an int in the C ABI */

extern void harness_fmu_message(fmi2ComponentEnvironment environment, fmi2String instance_name,
                                fmi2Status status, fmi2String category, fmi2String message);

void harness_fmu_logger(fmi2ComponentEnvironment environment, fmi2String instance_name,
                        fmi2Status status, fmi2String category, fmi2String message, ...) {
    if (message == NULL) {
        harness_fmu_message(environment, instance_name, status, category, "(no message)");
        return;
    }
    va_list args;
    va_start(args, message);
    int length = vsnprintf(NULL, 0, message, args);
    va_end(args);
    char *text = length >= 0 ? malloc((size_t)length + 1) : NULL;
    if (text == NULL) {
        /* Unformattable, or no memory: the format string itself still says something. */
        harness_fmu_message(environment, instance_name, status, category, message);
        return;
    }
    va_start(args, message);
    vsnprintf(text, (size_t)length + 1, message, args);
    va_end(args);
    harness_fmu_message(environment, instance_name, status, category, text);
    free(text);
}
