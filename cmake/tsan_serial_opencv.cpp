// Linked into every program of ThreadSanitizer builds only (deploy/sanitize.sh tsan): the test
// programs and the server and CLI processes they start (flashmat_tsan_serial_opencv).
// OpenCV hands cv::Mat::forEach and parallel_for_ to its TBB pool, whose synchronisation lives
// inside libtbb, which is not instrumented: TSan then reads every such loop as a race on the
// caller's stack (the closure, and the stack memory reused after the loop). Running OpenCV's
// loops serially removes only those reports; our own threads (worker pools, servers, torch's
// pool under its suppression) stay concurrent.
#include <opencv2/core/utility.hpp>

namespace {
const bool kOpenCvSerial = (cv::setNumThreads(0), true);
}  // namespace
