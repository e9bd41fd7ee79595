//! placeholder
fn main() {
    for e in std::fs::read_dir("/dev").unwrap() {
        let e = e.unwrap();
        let n = e.file_name();
        if n.to_string_lossy().starts_with("video") {
            println!("{:?}", n);
        }
    }
    println!("0 passed, 0 failed");
}
