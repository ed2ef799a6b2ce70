#pragma once
// The MPI run of this process, behind plain types: mfdc's distributed layer (this folder) is the
// only code that includes <mpi.h>, and only in its .cpp files.
//
// A process started by mpirun/mpiexec (Open MPI's OMPI_COMM_WORLD_SIZE, or PMI_SIZE / PMIX_RANK in
// the environment) initializes MPI once, on MpiContext::Initialize; any other run stays a single
// process with rank 0 of 1 and never touches MPI, so every command works unchanged without it.

#include <cstdint>
#include <string>
#include <vector>

namespace mfdc {

class MpiContext {
 public:
  /// Initializes MPI (thread level FUNNELED: OpenMP threads inside a rank, MPI calls from the
  /// main thread) when the process was launched by an MPI launcher; otherwise a no-op.
  /// Call once from main, before any other use.
  static void Initialize(int* argc, char*** argv);
  /// Finalizes MPI if Initialize started it.
  static void Finalize();
  /// Whether MPI was initialized (a launcher started this process; also under mpirun -n 1).
  static bool Active();
  static int Rank();
  static int Size();

  /// Collective operations over all ranks (identity when not Active).
  static double AllreduceSum(double v);
  static double AllreduceMax(double v);
  static std::int64_t AllreduceSum(std::int64_t v);
  static std::int64_t AllreduceMax(std::int64_t v);
  /// Element-wise over equal-length vectors, in place.
  static void AllreduceSum(std::vector<double>* v);
  static void AllreduceMin(std::vector<double>* v);
  static void AllreduceMax(std::vector<double>* v);
  /// Every rank's string, in rank order, on rank 0 (empty elsewhere).
  static std::vector<std::string> GatherToRoot(const std::string& mine);
  /// Rank 0's string on every rank.
  static std::string Broadcast(const std::string& from_root);
  /// Ranks that share this node (its memory and cores); 1 when not Active. Collective.
  static int RanksOnThisNode();
  static void Barrier();
  /// Aborts every rank with a message (for errors one rank meets that the others would wait on).
  [[noreturn]] static void Abort(const std::string& message, int code = 1);
};

}  // namespace mfdc
