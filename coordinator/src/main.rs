//! `swarm-coordinator`: argument parsing, then the iceoryx2 driver of its role (`dstc_ipc::coordinator`).

fn main() {
    let args: dstc_ipc::coordinator::CoordinatorArgs = dstc_node::parse_cli();
    dstc_node::process_main("swarm-coordinator", &args.node, || dstc_ipc::coordinator::run(&args))
}
