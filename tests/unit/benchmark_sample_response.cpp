// The benchmark sample controller's discrete filter on a given input, for
// tests/unit/test_benchmark_sample.py (which compares it with scipy's Tustin
// discretisation of the same transfer functions).
// Usage: benchmark_sample_response CONTROL_RATE_HZ < "x_t x_m" per line
// Prints x_cmd of DOF 0 per line (the six DOFs get the same input; the
// other five must agree with it, or it exits 1).
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "services/controller/benchmark_sample.hpp"

int main(int argc, char** argv) {
  using namespace marths::controller;
  if (argc != 2) {
    std::fprintf(stderr, "usage: benchmark_sample_response CONTROL_RATE_HZ < input\n");
    return 2;
  }
  try {
    BenchmarkSample s = make_benchmark_sample("benchmark_sample", 1.0 / std::atof(argv[1]));
    double xt = 0.0, xm = 0.0;
    while (std::scanf("%lf %lf", &xt, &xm) == 2) {
      marths::Vec6 t, m, u;
      t.fill(xt);
      m.fill(xm);
      s.update(t, m, u);
      for (int i = 1; i < 6; ++i)
        if (u[i] != u[0]) return 1;
      std::printf("%.17g\n", u[0]);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "benchmark_sample_response: %s\n", e.what());
    return 2;
  }
  return 0;
}
