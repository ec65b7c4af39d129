/* The MPI calls of the sweep driver, in a module of their own (hscara_mpi.so, built from
 * mpi_glue.c and linked to MPI) that the tool loads only when it runs under mpirun
 * (mpi_exec.c): linking MPI into the tool made every process load the MPI runtime and
 * its dependencies at start. Messages are bytes; -1 as source or tag is "any". */
#ifndef HSCARA_STUDY_MPI_GLUE_H
#define HSCARA_STUDY_MPI_GLUE_H

typedef struct hs_mpi_ops {
  int (*init)(int *argc, char ***argv, int *rank, int *size); /* 0 on success */
  void (*finalize)(void);
  int (*send)(const void *buf, int n, int dest, int tag);     /* 0 on success */
  void (*recv)(void *buf, int n, int src, int tag, int *got_src, int *got_tag);
  void (*iprobe)(int tag, int *flag, int *src);
} hs_mpi_ops;

/* the module's one entry point */
#define HS_MPI_GLUE_ENTRY "hs_mpi_glue_ops"
const hs_mpi_ops *hs_mpi_glue_ops(void);

#endif
