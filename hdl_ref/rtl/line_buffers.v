// The per-lane 3-line buffers of the convolution unit (Fast Reactive Grasping section III-C-1, Fig. 5; design.md
// section 5; `sim::linebuf`).
//
// Each lane keeps the two previous rows of its input plane in two line FIFOs of W + 2 column
// entries (left padding, W pixels, right padding). Every column entry `entry` shifts one pixel
// per lane in: the FIFO outputs at that entry are the upper two rows of the new window column,
// FIFO 1's output moves into FIFO 2 and the new pixel into FIFO 1. The lanes share one
// control, so the cells of both FIFOs of all lanes at one entry are one memory word
// (distributed RAM, asynchronous read, written at the entry's clock edge).
//
// The simulator clears the FIFOs at the start of a pass (the rows above row 0 are zero
// padding). Clearing 90 words in one cycle is not a RAM operation, so the hardware gates the
// FIFO outputs instead: `row_ge1` enables the row above, `row_ge2` the row two above. Every
// row of a pass writes every entry it reads, so the gated outputs equal the cleared ones.

module line_buffers #(
    parameter LANES = 12,
    parameter ENTRIES = 90,
    parameter EW = 7
) (
    input  wire               clk,
    input  wire               shift,
    input  wire [EW-1:0]      entry,
    input  wire               row_ge1,
    input  wire               row_ge2,
    input  wire [8*LANES-1:0] pixels,
    output wire [8*LANES-1:0] up2,
    output wire [8*LANES-1:0] up1
);
    // {FIFO 2 word, FIFO 1 word} of every lane at one column entry.
    (* ram_style = "distributed" *) reg [16*LANES-1:0] cells [0:ENTRIES-1];

    wire [16*LANES-1:0] word = cells[entry];
    wire [8*LANES-1:0] fifo2 = word[16*LANES-1:8*LANES];
    wire [8*LANES-1:0] fifo1 = word[8*LANES-1:0];

    assign up2 = row_ge2 ? fifo2 : {8*LANES{1'b0}};
    assign up1 = row_ge1 ? fifo1 : {8*LANES{1'b0}};

    always @(posedge clk) begin
        if (shift) cells[entry] <= {fifo1, pixels};
    end
endmodule
