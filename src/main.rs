fn main() -> std::process::ExitCode {
    hrlnav::cli::main()
}
