/* The tool's MPI driver for sweeps (compiled into the hscara executable only, so that
 * the libraries never depend on an MPI runtime). Rank 0 owns the results database and
 * hands cases to the other ranks one at a time (hs_exec); every other rank runs them,
 * each in a forked worker of its own. Without MPI (HSCARA_HAVE_MPI undefined) these are
 * stubs: hs_mpi_begin returns 0. */
#ifndef HSCARA_STUDY_MPI_EXEC_H
#define HSCARA_STUDY_MPI_EXEC_H

#include "hscara/sweep.h"

/* Under mpirun with more than one rank: initialises MPI and returns 1, with this
 * process's rank and the number of ranks; otherwise 0 (rank 0 of 1). Every process calls
 * hs_mpi_end before it exits: on rank 0 it releases the workers still waiting. */
int hs_mpi_begin(int *argc, char ***argv, int *rank, int *size);
void hs_mpi_end(void);
/* Ranks other than 0: run the cases rank 0 sends until it says stop. */
int hs_mpi_worker(hs_case_fn fn, void *ctx, double timeout, hs_error *err);
/* Rank 0: the other ranks as an executor (hs_sweep_options.exec). */
int hs_mpi_exec_create(hs_exec **out, hs_error *err);

#endif
