// Linked into the .vdb fuzz target alone. OpenVDB allocates what a damaged size in the file asks
// for (io::bloscFromStream: new char[size], the size read from the stream). In a user's process a
// request beyond the machine throws std::bad_alloc, which voxlens turns into one line naming the
// file. Under ASan a failed operator new aborts instead, whatever allocator_may_return_null says:
// its operator new reports the failure rather than throw. So this target's operator new throws
// std::bad_alloc, as the C++ runtime does, for one request over the fuzz label's malloc limit
// (-rss_limit_mb=2048 in run-fuzz.sh), and allocates everything else through ASan's malloc, which
// still checks every access. Every variant that pairs with malloc and free is replaced, so that
// ASan sees matching allocation and release.
#include <cstdlib>
#include <new>

namespace {

constexpr std::size_t kLargestRequest = std::size_t(2) << 30;

void* allocate(std::size_t size) noexcept { return size > kLargestRequest ? nullptr : std::malloc(size ? size : 1); }

void* allocateOrThrow(std::size_t size) {
  void* memory = allocate(size);
  if (!memory) throw std::bad_alloc();
  return memory;
}

}  // namespace

void* operator new(std::size_t size) { return allocateOrThrow(size); }
void* operator new[](std::size_t size) { return allocateOrThrow(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return allocate(size); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return allocate(size); }
void operator delete(void* memory) noexcept { std::free(memory); }
void operator delete[](void* memory) noexcept { std::free(memory); }
void operator delete(void* memory, std::size_t) noexcept { std::free(memory); }
void operator delete[](void* memory, std::size_t) noexcept { std::free(memory); }
void operator delete(void* memory, const std::nothrow_t&) noexcept { std::free(memory); }
void operator delete[](void* memory, const std::nothrow_t&) noexcept { std::free(memory); }
