// The FPGA side of the microcontroller link (Fast Reactive Grasping section III-C and Fig. 4; design.md sections 4
// and 5; `sim::link::McuLink`): a byte-wise parallel interface with a request/strobe
// handshake.
//
// - `req` (to the MCU): asked in a cycle in which the shadow weight register is free after the
//   edge (`accept`: at the start of an inference, or in the cycle a pass swaps the registers),
//   the receiver is idle and records of the inference are still to come. That cycle is the
//   first cycle of the record's first slot.
// - The MCU answers with `header_slots` command slots (the record select) and then the
//   record's 112 data bytes; `stb` marks the last FPGA cycle of each slot (the MCU's byte
//   period seen through the FPGA's synchroniser, `byte_cycles` cycles) with the slot's byte on
//   `data`. A data byte is strobed into the shadow register at that edge.
// - While the shadow is full `accept` is low and no record is requested: the back-pressure
//   that makes the link idle during pooling and upsampling.

module mcu_link #(
    parameter RECORDS = 43
) (
    input  wire       clk,
    input  wire       clear,
    input  wire       accept,
    input  wire [7:0] header_slots,
    output wire       req,
    input  wire       stb,
    input  wire [7:0] data,
    output wire       byte_stb,
    output wire [7:0] byte_data,
    output reg        busy
);
    reg [8:0] slot;
    reg [7:0] records;

    assign req = accept && !busy && records != RECORDS;

    wire active = busy || req;
    wire [8:0] slot_now = busy ? slot : 9'd0;
    wire data_slot = slot_now >= {1'b0, header_slots};
    wire last_slot = slot_now == {1'b0, header_slots} + 9'd111;

    assign byte_stb = active && stb && data_slot;
    assign byte_data = data;

    always @(posedge clk) begin
        if (clear) begin
            busy <= 1'b0;
            slot <= 9'd0;
            records <= 8'd0;
        end else begin
`ifndef SYNTHESIS
            if (stb && !active) begin
                $display("FAIL: link strobe while no record was requested");
                $finish;
            end
`endif
            if (active) begin
                if (stb && last_slot) begin
                    busy <= 1'b0;
                    records <= records + 8'd1;
                end else begin
                    busy <= 1'b1;
                    slot <= stb ? slot_now + 9'd1 : slot_now;
                end
            end
        end
    end
endmodule
