# Shared by the lab scripts (sourced, not run): the medvs calls each lab makes, with its
# results in $OUT/<case>. The sourcing script sets LAB (its name, for messages), SCN (the
# folder of the shipped scenarios) and OUT (the results folder).

command -v medvs >/dev/null || { echo "$LAB: medvs is not on PATH (pip install . first)" >&2; exit 1; }
mkdir -p "$OUT"

# run NAME SCENARIO [--set ...]: one medvs run into $OUT/NAME
run() {
    local name=$1 file=$2
    shift 2
    echo "+ medvs run $file.yaml --out $OUT/$name $*" >&2
    medvs run "$SCN/$file.yaml" --out "$OUT/$name" --quiet "$@" || echo "$LAB: $name failed" >&2
}

# comp NAME SCENARIO CONTROLLERS [--set ...]: medvs compare into $OUT/NAME, its table in $OUT/NAME.txt
comp() {
    local name=$1 file=$2 ctrls=$3
    shift 3
    echo "+ medvs compare $file.yaml --controllers $ctrls --out $OUT/$name $*" >&2
    medvs compare "$SCN/$file.yaml" --controllers "$ctrls" --out "$OUT/$name" "$@" > "$OUT/$name.txt" \
        || echo "$LAB: $name failed" >&2
}

# ana NAME SCENARIO [--controllers ...] [--set ...]: medvs analyze, its output in $OUT/NAME.txt
ana() {
    local name=$1 file=$2
    shift 2
    echo "+ medvs analyze $file.yaml --out $OUT/$name $*" >&2
    medvs analyze "$SCN/$file.yaml" --out "$OUT/$name" "$@" > "$OUT/$name.txt" || echo "$LAB: $name failed" >&2
}
