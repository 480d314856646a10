// arsim-keys: CURVE key pairs for the stream. `generate NAME` writes
// NAME.key (keep it private) and NAME.pub (hand it out): a server's .pub goes
// to its clients (--server-key), a client's .pub into the server's --allow folder.
#include <iostream>

#include <CLI/CLI.hpp>

#include "wire/curve.h"

int main(int argc, char** argv) {
  CLI::App app{"arsim-keys: CURVE key pairs for arsim's stream"};
  app.require_subcommand(1);
  auto* gen = app.add_subcommand("generate", "write DIR/NAME.key and DIR/NAME.pub");
  std::string name, dir = ".";
  gen->add_option("name", name, "key name (e.g. server, or the client's machine)")->required();
  gen->add_option("--dir", dir, "folder to write into (default .)");
  auto* show = app.add_subcommand("show", "print a key file's public key");
  std::string file;
  show->add_option("file", file, ".key or .pub file")->required()->check(CLI::ExistingFile);
  CLI11_PARSE(app, argc, argv);
  try {
    if (gen->parsed()) {
      const auto keys = arsim::wire::generate_curve_keys();
      arsim::wire::write_curve_keys(dir, name, keys);
      std::cout << "wrote " << dir << "/" << name << ".key (private) and " << dir << "/" << name
                << ".pub\npublic key " << keys.public_key << "\n";
    } else {
      std::cout << arsim::wire::read_curve_keys(file).public_key << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "arsim-keys: " << e.what() << "\n";
    return 1;
  }
}
