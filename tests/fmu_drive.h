/* A small FMI 2.0 co-simulation importer for hscara's tests, written from the standard
 * alone (it shares no code with the FMU): reads an unpacked FMU's modelDescription.xml,
 * loads binaries/<platform>/<modelIdentifier>.so|.dll, checks that every declared start
 * value reads back, and drives the FMU from a record (hscara run's CSV): at every row the
 * FMU's inputs that the record has a column of (u1, u2; theta1_ref, theta2_ref) are set
 * from that row, the rest stay at their start values, one fmi2DoStep to the next row's
 * time, and every output that the record has a column of is compared with the next row
 * (u1, u2 of a loop: the command held over the step, the row the step started from)
 * within tol x that column's scale (its largest magnitude over the record).
 * Plain C11 and the platform's loader (dlopen, or LoadLibrary on Windows): the same file
 * builds the Linux test and, with FMU_DRIVE_MAIN, the win64 program run under wine. */
#ifndef HSCARA_TESTS_FMU_DRIVE_H
#define HSCARA_TESTS_FMU_DRIVE_H

typedef struct fmu_drive_result {
  long rows;            /* record rows compared */
  int inputs_driven;    /* inputs set from the record */
  int outputs_compared; /* outputs compared with a record column */
  int starts_checked;   /* declared start values read back */
  double worst;         /* largest |FMU - record| / scale */
  char worst_what[160]; /* which output at which time */
  char msg[1024];       /* why it failed (an FMU's log message, a deviation) */
} fmu_drive_result;

/* fmu_dir: the unpacked FMU; lib: the binary to load, NULL = the FMU's own for this
 * platform; record: the CSV; max_rows: rows to drive (<= 0: all). 0 when every output
 * matched within tol, 1 when one did not or a start value did not read back, 2 on an
 * error (unreadable file, an FMI call failing); res->msg says which. */
int fmu_drive(const char *fmu_dir, const char *lib, const char *record, double tol,
              long max_rows, fmu_drive_result *res);

#endif
