// The allocation tests' counter (alloc_counter.cpp): set t_counting, run the
// real-time code, read t_allocations. Link alloc_counter.cpp into the test.
#pragma once

namespace marths_test {

extern thread_local bool t_counting;
extern thread_local long t_allocations;

}  // namespace marths_test
