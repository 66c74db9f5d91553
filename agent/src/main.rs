//! `swarm-agent`: argument parsing, then the iceoryx2 driver of its role (`dstc_ipc::agent`).

fn main() {
    let args: dstc_ipc::agent::AgentArgs = dstc_node::parse_cli();
    let name = format!("swarm-agent {}", args.id);
    dstc_node::process_main(&name, &args.node, || dstc_ipc::agent::run(&args))
}
