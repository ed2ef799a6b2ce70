#include "distributed/mpi_context.h"

#include <mpi.h>

#include <cstdio>
#include <cstdlib>

namespace mfdc {

namespace {

bool g_active = false;
int g_rank = 0, g_size = 1;

bool LaunchedByMpi() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"}) {
    if (std::getenv(name) != nullptr) return true;
  }
  return false;
}

void AllreduceVector(std::vector<double>* v, MPI_Op op) {
  if (!g_active || v->empty()) return;
  MPI_Allreduce(MPI_IN_PLACE, v->data(), static_cast<int>(v->size()), MPI_DOUBLE, op, MPI_COMM_WORLD);
}

}  // namespace

void MpiContext::Initialize(int* argc, char*** argv) {
  if (g_active || !LaunchedByMpi()) return;
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &g_rank);
  MPI_Comm_size(MPI_COMM_WORLD, &g_size);
  g_active = true;
}

void MpiContext::Finalize() {
  if (!g_active) return;
  MPI_Finalize();
  g_active = false;
}

bool MpiContext::Active() { return g_active; }
int MpiContext::Rank() { return g_rank; }
int MpiContext::Size() { return g_size; }

double MpiContext::AllreduceSum(double v) {
  if (g_active) MPI_Allreduce(MPI_IN_PLACE, &v, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  return v;
}
double MpiContext::AllreduceMax(double v) {
  if (g_active) MPI_Allreduce(MPI_IN_PLACE, &v, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
  return v;
}
std::int64_t MpiContext::AllreduceSum(std::int64_t v) {
  if (g_active) MPI_Allreduce(MPI_IN_PLACE, &v, 1, MPI_INT64_T, MPI_SUM, MPI_COMM_WORLD);
  return v;
}
std::int64_t MpiContext::AllreduceMax(std::int64_t v) {
  if (g_active) MPI_Allreduce(MPI_IN_PLACE, &v, 1, MPI_INT64_T, MPI_MAX, MPI_COMM_WORLD);
  return v;
}
void MpiContext::AllreduceSum(std::vector<double>* v) { AllreduceVector(v, MPI_SUM); }
void MpiContext::AllreduceMin(std::vector<double>* v) { AllreduceVector(v, MPI_MIN); }
void MpiContext::AllreduceMax(std::vector<double>* v) { AllreduceVector(v, MPI_MAX); }

std::vector<std::string> MpiContext::GatherToRoot(const std::string& mine) {
  if (!g_active) return {mine};
  const int length = static_cast<int>(mine.size());
  std::vector<int> lengths(static_cast<size_t>(g_size)), offsets(static_cast<size_t>(g_size));
  MPI_Gather(&length, 1, MPI_INT, lengths.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::string all;
  if (g_rank == 0) {
    int total = 0;
    for (int r = 0; r < g_size; ++r) {
      offsets[static_cast<size_t>(r)] = total;
      total += lengths[static_cast<size_t>(r)];
    }
    all.resize(static_cast<size_t>(total));
  }
  MPI_Gatherv(mine.data(), length, MPI_CHAR, all.data(), lengths.data(), offsets.data(), MPI_CHAR, 0, MPI_COMM_WORLD);
  std::vector<std::string> out;
  if (g_rank == 0) {
    for (int r = 0; r < g_size; ++r) {
      out.push_back(all.substr(static_cast<size_t>(offsets[static_cast<size_t>(r)]), static_cast<size_t>(lengths[static_cast<size_t>(r)])));
    }
  }
  return out;
}

std::string MpiContext::Broadcast(const std::string& from_root) {
  if (!g_active) return from_root;
  std::int64_t length = static_cast<std::int64_t>(from_root.size());
  MPI_Bcast(&length, 1, MPI_INT64_T, 0, MPI_COMM_WORLD);
  std::string s = g_rank == 0 ? from_root : std::string(static_cast<size_t>(length), '\0');
  MPI_Bcast(s.data(), static_cast<int>(length), MPI_CHAR, 0, MPI_COMM_WORLD);
  return s;
}

int MpiContext::RanksOnThisNode() {
  if (!g_active) return 1;
  MPI_Comm node;
  MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node);
  int size = 1;
  MPI_Comm_size(node, &size);
  MPI_Comm_free(&node);
  return size;
}

void MpiContext::Barrier() {
  if (g_active) MPI_Barrier(MPI_COMM_WORLD);
}

void MpiContext::Abort(const std::string& message, int code) {
  std::fprintf(stderr, "mfdc: error: %s\n", message.c_str());
  std::fflush(stderr);
  if (g_active) MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);
}

}  // namespace mfdc
