// The heap allocation counter of the allocation tests: malloc and its kin
// replaced for the whole test program, counting per thread while asked.
// Under AddressSanitizer, which owns malloc, its allocation hook counts
// instead (replacing malloc there breaks ASan's start-up).
#include "tests/unit/alloc_counter.hpp"

#include <cstddef>

#if defined(__SANITIZE_ADDRESS__)
#define MARTHS_ALLOC_HOOK 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define MARTHS_ALLOC_HOOK 1
#endif
#endif

#ifdef MARTHS_ALLOC_HOOK
// Declared here rather than from <sanitizer/allocator_interface.h>: GCC's
// libasan has the function, but GCC does not ship that header (clang does).
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));
#else
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
}
#endif

namespace marths_test {
thread_local bool t_counting = false;
thread_local long t_allocations = 0;
}  // namespace marths_test

namespace {
inline void count() {
  if (marths_test::t_counting) ++marths_test::t_allocations;
}
}  // namespace

#ifdef MARTHS_ALLOC_HOOK
namespace {
void on_malloc(const volatile void*, std::size_t) { count(); }
void on_free(const volatile void*) {}
const int kInstalled = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
}  // namespace
#else
extern "C" {
void* malloc(std::size_t n) {
  count();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t m) {
  count();
  return __libc_calloc(n, m);
}
void* realloc(void* p, std::size_t n) {
  count();
  return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t a, std::size_t n) {
  count();
  return __libc_memalign(a, n);
}
void* memalign(std::size_t a, std::size_t n) {
  count();
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, std::size_t a, std::size_t n) {
  count();
  void* p = __libc_memalign(a, n);
  if (!p) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}
#endif
