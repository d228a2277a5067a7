use super::*;

fn read(bytes: &[u8]) -> Result<Value> {
    let mut none = |_: Value| -> std::result::Result<Value, String> { Err("none here".into()) };
    load(bytes, &mut 0, &mut none)
}

fn s(v: &str) -> Value {
    Value::Str(v.into())
}

/// Bytes from CPython's `pickle.dumps(..., protocol=2)`.
#[test]
fn reads_what_cpython_writes() {
    assert_eq!(
        read(b"\x80\x02}q\x00X\x01\x00\x00\x00aq\x01K\x01s.").unwrap(),
        Value::Dict(vec![(s("a"), Value::Int(1))])
    );
    let od = b"\x80\x02ccollections\nOrderedDict\nq\x00)Rq\x01X\x01\x00\x00\x00wq\x02]q\x03(K\x01G@\x04\x00\x00\x00\x00\x00\x00N\x88es.";
    assert_eq!(
        read(od).unwrap(),
        Value::Dict(vec![(
            s("w"),
            Value::List(vec![Value::Int(1), Value::Float(2.5), Value::None, Value::Bool(true)])
        )])
    );
    let mixed = b"\x80\x02}q\x00(X\x03\x00\x00\x00bigq\x01\x8a\t\x00\x00\x00\x00\x00\x00\x00\x00@X\x03\x00\x00\x00negq\x02J\xfb\xff\xff\xffX\x01\x00\x00\x00tq\x03K\x01K\x02K\x03\x87q\x04u.";
    let Value::Dict(d) = read(mixed).unwrap() else {
        panic!("a dict")
    };
    assert_eq!(d[0].1, Value::BigInt(vec![0, 0, 0, 0, 0, 0, 0, 0, 0x40]));
    assert_eq!(d[1].1, Value::Int(-5));
    assert_eq!(d[2].1, Value::Tuple(vec![Value::Int(1), Value::Int(2), Value::Int(3)]));
}

/// The memory attacks: a list doubled 40 times through the memo (a 340-byte file), and
/// 300 000 nested lists. Both refused with a clear error, memory and stack bounded.
#[test]
fn refuses_pickles_that_expand_past_their_size() {
    let mut p = b"\x80\x02]q\x000".to_vec();
    for _ in 0..40 {
        p.extend_from_slice(b"(h\x00h\x00lq\x000");
    }
    p.extend_from_slice(b"h\x00.");
    let e = read(&p).unwrap_err().to_string();
    assert!(e.contains("copies more than"), "{e}");
    let mut deep = b"\x80\x02".to_vec();
    deep.extend(std::iter::repeat_n(b']', 300_000));
    deep.extend(std::iter::repeat_n(b'a', 299_999));
    deep.push(b'.');
    let e = read(&deep).unwrap_err().to_string();
    assert!(e.contains("values open at once"), "{e}");
    // What a real state dict does with its memo stays well inside the budget.
    let mut fine = b"\x80\x02]q\x00".to_vec();
    for _ in 0..1000 {
        fine.extend_from_slice(b"h\x00K\x01a0");
    }
    fine.push(b'.');
    assert!(read(&fine).is_ok());
}

#[test]
fn refuses_what_a_state_dict_never_holds() {
    let e = read(b"\x80\x02cos\nsystem\nq\x00X\x02\x00\x00\x00lsq\x01\x85q\x02Rq\x03.").unwrap_err();
    assert!(matches!(&e, Error::Global { name, .. } if name == "os.system"), "{e}");
    let e = read(b"\x80\x02cbuiltins\neval\n.").unwrap_err();
    assert!(e.to_string().contains("builtins.eval"), "{e}");
    assert!(
        read(b"\x80\x02}q\x00X\x01\x00\x00\x00")
            .unwrap_err()
            .to_string()
            .contains("truncated")
    );
    assert!(read(b"\x80\x02s.").unwrap_err().to_string().contains("underflow"));
    assert!(read(b"\x80\x02h\x07.").unwrap_err().to_string().contains("memo 7"));
    assert!(read(b"\x80\x02\xff.").unwrap_err().to_string().contains("opcode 0xff"));
    assert!(
        read(b"\x80\x02(K\x01K\x02\x81.")
            .unwrap_err()
            .to_string()
            .contains("object construction")
    );
}
