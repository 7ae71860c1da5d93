// flashmat: the command-line client (see cli_usage()). Thin: everything lives in
// flashmat_client, which is torch-free, so the client starts instantly.
#include <iostream>

#include "flashmat/client/cli.h"

int main(int argc, char** argv) {
  return flashmat::client::run_cli(std::vector<std::string>(argv + 1, argv + argc), std::cout,
                                   std::cerr);
}
