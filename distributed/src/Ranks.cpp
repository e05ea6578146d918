#include <voxlens/distributed/Distributed.h>

#include <mpi.h>

#include <cstdlib>
#include <string>

namespace voxlens {

namespace {

/// The number of processes a launcher started this one among, from its environment.
int launchedAmong() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const char* size = std::getenv(name)) return std::atoi(size);
  return 1;
}

}  // namespace

std::unique_ptr<Ranks> Ranks::joinIfLaunched(int& argc, char**& argv) {
  if (launchedAmong() <= 1) return nullptr;
  int provided = 0;
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);  // MPI from the main thread; TBB works within a rank
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  return std::unique_ptr<Ranks>(new Ranks(rank, size));
}

Ranks::~Ranks() { MPI_Finalize(); }

void Ranks::together(const std::function<void()>& step) const {
  std::string message;
  bool failed = false;
  try {
    step();
  } catch (const std::bad_alloc&) {
    failed = true;
    message = "out of memory";
  } catch (const std::exception& e) {
    failed = true;
    message = e.what();
  }
  int mine = failed ? rank_ : size_, first = size_;
  MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  if (first == size_) return;
  // The first failing rank tells rank 0 why.
  if (first != 0 && rank_ == first)
    MPI_Send(message.data(), int(message.size()), MPI_CHAR, 0, 0, MPI_COMM_WORLD);
  if (first != 0 && rank_ == 0) {
    MPI_Status status;
    MPI_Probe(first, 0, MPI_COMM_WORLD, &status);
    int length = 0;
    MPI_Get_count(&status, MPI_CHAR, &length);
    message.assign(std::size_t(length), '\0');
    MPI_Recv(message.data(), length, MPI_CHAR, first, 0, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    message = "rank " + std::to_string(first) + " of " + std::to_string(size_) + ": " + message;
  }
  if (rank_ == 0) throw Error(message);
  throw OtherRankFailed(message);
}

}  // namespace voxlens
