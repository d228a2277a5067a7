//! `vo-stage`: one stage of the pipeline as its own process (normally started by vo-daemon).
//! See `vo_daemon::contract` for what an implementation must read and write.

fn main() {
    std::process::exit(vo_daemon::stages::main(std::env::args_os()));
}
