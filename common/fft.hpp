// One real FFTW transform pair of length n over owned, aligned buffers
// (RAII: plans and buffers are freed with the object). Unnormalised, as
// FFTW: backward(forward(x)) = n x.
#pragma once

#include <complex>
#include <new>
#include <stdexcept>
#include <string>

#include <fftw3.h>

namespace marths::sysid {

class RealFft {
 public:
  explicit RealFft(int n)
      : n_(n),
        time_(static_cast<double*>(fftw_malloc(sizeof(double) * static_cast<std::size_t>(n)))),
        freq_(static_cast<fftw_complex*>(fftw_malloc(sizeof(fftw_complex) * static_cast<std::size_t>(n / 2 + 1)))) {
    if (time_ == nullptr || freq_ == nullptr) {
      release();
      throw std::bad_alloc();
    }
    forward_ = fftw_plan_dft_r2c_1d(n, time_, freq_, FFTW_ESTIMATE);
    backward_ = fftw_plan_dft_c2r_1d(n, freq_, time_, FFTW_ESTIMATE);
    if (forward_ == nullptr || backward_ == nullptr) {
      release();
      throw std::runtime_error("fftw: cannot plan a real transform of length " + std::to_string(n));
    }
  }
  ~RealFft() { release(); }
  RealFft(const RealFft&) = delete;
  RealFft& operator=(const RealFft&) = delete;

  int size() const { return n_; }
  double* time() { return time_; }
  // fftw_complex is layout-compatible with std::complex<double>.
  std::complex<double>* freq() { return reinterpret_cast<std::complex<double>*>(freq_); }
  void forward() { fftw_execute(forward_); }   // time -> freq (bins 0..n/2)
  void backward() { fftw_execute(backward_); } // freq -> time, destroys freq

 private:
  void release() noexcept {
    if (forward_ != nullptr) fftw_destroy_plan(forward_);
    if (backward_ != nullptr) fftw_destroy_plan(backward_);
    fftw_free(time_);
    fftw_free(freq_);
  }

  int n_;
  double* time_;
  fftw_complex* freq_;
  fftw_plan forward_ = nullptr, backward_ = nullptr;
};

}  // namespace marths::sysid
