//! `swarm-plant`: argument parsing, then the iceoryx2 driver of its role (`dstc_ipc::plant`).

fn main() {
    let args: dstc_ipc::plant::PlantArgs = dstc_node::parse_cli();
    dstc_node::process_main("swarm-plant", &args.node, || dstc_ipc::plant::run(&args))
}
