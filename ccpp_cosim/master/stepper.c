/* The master's batched step: the exchange and doStep of a run of consecutive FMI 2.0 FMUs in
 * one native call, so that a communication step costs Python one call instead of one ctypes
 * call per set, doStep and get of every FMU (ccpp_cosim/master/native_step.py builds the tables
 * and explains the rest).
 *
 * Each FMU's entry holds its instance, its FMI functions (as fmpy loaded them from the FMU's
 * library), and per type (Real, Integer, Boolean) the value references and bus slots of its
 * inputs and outputs. Per FMU, in order: unit conversions on the Real bus, the inputs gathered
 * from the buses and set, type by type, unless bit for bit what was last set (an FMU keeps an
 * input until it is set again, FMI 2.0 section 4.2.4); fmi2DoStep; the outputs got straight
 * into the bus (outputs of one type sit in consecutive slots). Gauss-Seidel does this FMU after
 * FMU; Jacobi sets every FMU's inputs, then steps every FMU, then gets every FMU's outputs.
 *
 * The batch is a sequence of operations (3 per FMU) and stops at the first status worse than
 * Warning, saying where: the caller names the FMU and function exactly as the one-call-at-a-time
 * path does, and resumes after an operation it accepts (a Discard that asks to end the run).
 *
 * A batch may record each step it completes in one go (no status worse than Warning): the row's
 * time and a copy of each recorded bus go into the next row of the results' block
 * (ccpp_cosim/master/results.py), so that the caller sees a row only every ``sync_at`` rows,
 * when the call returns SYNC before stepping (the block full, or due for a flush check).
 */

#include <stdint.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

enum { REAL = 0, INTEGER = 1, BOOLEAN = 2, KINDS = 3 };
enum { WRITE = 0, STEP = 1, READ = 2, PHASES = 3 };

typedef struct {
    fmi2Component component;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetRealTYPE *get_real;
    fmi2GetIntegerTYPE *get_integer;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2DoStepTYPE *do_step;
    double step;                              /* communication step of this FMU [s] */
    int32_t *inputs_sent;                     /* 0: the next write sets every input */
    int64_t n_in[KINDS];
    const fmi2ValueReference *in_vr[KINDS];
    const int64_t *in_slot[KINDS];            /* bus slots feeding the inputs */
    void *in_values[KINDS];                   /* the values last set (n_in of them) */
    int64_t n_out[KINDS];
    const fmi2ValueReference *out_vr[KINDS];
    void *out_values[KINDS];                  /* the first of the outputs' bus slots */
    int64_t n_convert;                        /* unit conversions: real[to] = real[from]*scale + offset */
    const int64_t *convert_from;
    const int64_t *convert_to;
    const double *convert_scale;
    const double *convert_offset;
} ccpp_fmu;

typedef struct {
    double *times;                            /* the block's times; NULL: nothing recorded */
    char *blocks[KINDS];                      /* the block of each recorded bus (row after row) */
    const void *buses[KINDS];
    int64_t row_bytes[KINDS];                 /* one bus's size [bytes] */
    int64_t n_blocks;
    int64_t row;                              /* the next row to fill */
    int64_t sync_at;                          /* return SYNC before filling this row */
    double start;                             /* the run's start time [s] */
    double h;                                 /* its communication step [s] */
    int64_t step;                             /* the step now taken: from start + step h */
} ccpp_record;

enum { SYNC = -1 };

typedef struct {
    const ccpp_fmu *fmus;
    int64_t n;
    int64_t jacobi;      /* 1: every FMU's inputs, then every doStep, then every FMU's outputs */
    double *real;        /* the buses */
    int32_t *integer;
    int32_t *boolean;
    int64_t position;    /* the operation to start at (0 after a completed batch); the failed one */
    int64_t kind;        /* the type of the set or get that failed */
    ccpp_record record;
} ccpp_batch;

static int write_inputs(const ccpp_fmu *f, const ccpp_batch *buses, int64_t *failed_kind)
{
    for (int64_t k = 0; k < f->n_convert; ++k) {
        double scaled = buses->real[f->convert_from[k]] * f->convert_scale[k];
        buses->real[f->convert_to[k]] = scaled + f->convert_offset[k];
    }
    const int sent = *f->inputs_sent;
    for (int kind = 0; kind < KINDS; ++kind) {
        int64_t n = f->n_in[kind];
        if (n == 0)
            continue;
        const int64_t *slot = f->in_slot[kind];
        int changed = !sent;
        fmi2Status status;
        if (kind == REAL) {
            double *values = f->in_values[kind];
            for (int64_t k = 0; k < n; ++k) {
                double value = buses->real[slot[k]];
                if (memcmp(&value, &values[k], sizeof value) != 0) {
                    values[k] = value;
                    changed = 1;
                }
            }
            if (!changed)
                continue;
            status = f->set_real(f->component, f->in_vr[kind], (size_t)n, values);
        } else {
            const int32_t *bus = kind == INTEGER ? buses->integer : buses->boolean;
            int32_t *values = f->in_values[kind];
            for (int64_t k = 0; k < n; ++k) {
                int32_t value = bus[slot[k]];
                if (value != values[k]) {
                    values[k] = value;
                    changed = 1;
                }
            }
            if (!changed)
                continue;
            status = kind == INTEGER
                ? f->set_integer(f->component, f->in_vr[kind], (size_t)n, (const fmi2Integer *)values)
                : f->set_boolean(f->component, f->in_vr[kind], (size_t)n, (const fmi2Boolean *)values);
        }
        if (status > fmi2Warning) {
            *failed_kind = kind;
            return status;
        }
    }
    *f->inputs_sent = 1;
    return fmi2OK;
}

static int read_outputs(const ccpp_fmu *f, int64_t *failed_kind)
{
    for (int kind = 0; kind < KINDS; ++kind) {
        int64_t n = f->n_out[kind];
        if (n == 0)
            continue;
        fmi2Status status =
            kind == REAL ? f->get_real(f->component, f->out_vr[kind], (size_t)n, f->out_values[kind])
            : kind == INTEGER
                ? f->get_integer(f->component, f->out_vr[kind], (size_t)n, f->out_values[kind])
                : f->get_boolean(f->component, f->out_vr[kind], (size_t)n, f->out_values[kind]);
        if (status > fmi2Warning) {
            *failed_kind = kind;
            return status;
        }
    }
    return fmi2OK;
}

static void record_row(ccpp_record *record)
{
    const int64_t row = record->row;
    /* as the master counts time (t0 + k h, in doubles, not contracted into a fused multiply-add) */
    record->times[row] = record->start + (double)(record->step + 1) * record->h;
    record->step += 1;
    for (int64_t b = 0; b < record->n_blocks; ++b)
        memcpy(record->blocks[b] + row * record->row_bytes[b], record->buses[b],
               (size_t)record->row_bytes[b]);
    record->row = row + 1;
}

/* Run the batch's operations from ``batch->position`` on, at communication point ``time``
 * [s]: 0 when all are done (position back to 0), else the status of the operation that failed,
 * with ``position`` (FMU * 3 + phase for Gauss-Seidel, phase * n + FMU for Jacobi) and ``kind``
 * saying which; the caller may resume after it by calling again with position + 1. A batch that
 * records fills a row after a step done in this one call, and returns SYNC instead of starting a
 * step when its row counter reached ``sync_at``. */
int ccpp_step(ccpp_batch *batch, double time)
{
    const int64_t n = batch->n, jacobi = batch->jacobi;
    const int whole = batch->position == 0;
    ccpp_record *record = &batch->record;
    if (whole && record->times != NULL && record->row >= record->sync_at)
        return SYNC;
    for (int64_t op = batch->position; op < n * PHASES; ++op) {
        const int64_t index = jacobi ? op % n : op / PHASES;
        const int64_t phase = jacobi ? op / n : op % PHASES;
        const ccpp_fmu *f = &batch->fmus[index];
        int status;
        if (phase == WRITE)
            status = write_inputs(f, batch, &batch->kind);
        else if (phase == STEP)
            status = f->do_step(f->component, time, f->step, fmi2True);
        else
            status = read_outputs(f, &batch->kind);
        if (status > fmi2Warning) {
            batch->position = op;
            return status;
        }
    }
    batch->position = 0;
    if (whole && record->times != NULL)
        record_row(record);
    return 0;
}
