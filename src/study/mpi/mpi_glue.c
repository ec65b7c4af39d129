/* The MPI calls of the sweep driver (mpi_glue.h): the module hscara_mpi.so. */
#include <mpi.h>

#include "mpi_glue.h"

static int g_init(int *argc, char ***argv, int *rank, int *size) {
  int inited = 0;
  MPI_Initialized(&inited);
  if (!inited && MPI_Init(argc, argv) != MPI_SUCCESS) return -1;
  MPI_Comm_rank(MPI_COMM_WORLD, rank);
  MPI_Comm_size(MPI_COMM_WORLD, size);
  return 0;
}

static void g_finalize(void) { MPI_Finalize(); }

static int g_send(const void *buf, int n, int dest, int tag) {
  return MPI_Send(buf, n, MPI_BYTE, dest, tag, MPI_COMM_WORLD) == MPI_SUCCESS ? 0 : -1;
}

static void g_recv(void *buf, int n, int src, int tag, int *got_src, int *got_tag) {
  MPI_Status st;
  MPI_Recv(buf, n, MPI_BYTE, src < 0 ? MPI_ANY_SOURCE : src, tag < 0 ? MPI_ANY_TAG : tag,
           MPI_COMM_WORLD, &st);
  if (got_src) *got_src = st.MPI_SOURCE;
  if (got_tag) *got_tag = st.MPI_TAG;
}

static void g_iprobe(int tag, int *flag, int *src) {
  MPI_Status st;
  *flag = 0;
  MPI_Iprobe(MPI_ANY_SOURCE, tag, MPI_COMM_WORLD, flag, &st);
  if (*flag) *src = st.MPI_SOURCE;
}

const hs_mpi_ops *hs_mpi_glue_ops(void) {
  static const hs_mpi_ops ops = {g_init, g_finalize, g_send, g_recv, g_iprobe};
  return &ops;
}
