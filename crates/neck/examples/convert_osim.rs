//! Converts the OpenSim head-neck model into the crate's data file:
//!
//! ```sh
//! cargo run --release -p myoface-neck --example convert_osim -- \
//!     ../shared/neck/Mortensen2014_rigidTorso.osim crates/neck/data/neck_model.json
//! ```

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, input, output] = args.as_slice() else {
        eprintln!("usage: convert_osim MODEL.osim OUT.json");
        std::process::exit(2);
    };
    let xml = std::fs::read_to_string(input).map_err(|e| format!("{input}: {e}"))?;
    let data = myoface_neck::osim::convert(&xml)?;
    std::fs::write(output, data.to_json() + "\n").map_err(|e| format!("{output}: {e}"))?;
    println!(
        "{output}: {} bodies, {} joints, {} muscles",
        data.bodies.len(),
        data.joints.len(),
        data.muscles.len()
    );
    Ok(())
}
